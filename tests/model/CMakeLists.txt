ct_add_test(NAME model_file_test SOURCES model_file_test.cc LIBS ct_model LABELS "unit")
