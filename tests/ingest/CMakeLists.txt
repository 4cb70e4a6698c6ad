ct_add_test(NAME ingest_core_test SOURCES ingest_core_test.cc LIBS ct_ingest_core LABELS "unit")
