ct_add_test(NAME trainer_core_test SOURCES trainer_core_test.cc LIBS ct_trainer_core LABELS "unit")
