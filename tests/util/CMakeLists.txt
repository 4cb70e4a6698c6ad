ct_add_test(NAME util_csv_test SOURCES csv_test.cc LIBS ct_util LABELS "unit")
