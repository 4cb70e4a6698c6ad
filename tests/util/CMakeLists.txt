ct_add_test(NAME util_csv_test SOURCES csv_test.cc LIBS ct_util LABELS "unit")
ct_add_test(NAME util_lru_cache_test SOURCES lru_cache_test.cc LIBS ct_util LABELS "unit")
ct_add_test(NAME util_uuid_test SOURCES uuid_test.cc LIBS ct_util LABELS "unit")
ct_add_test(NAME util_sha256_test SOURCES sha256_test.cc LIBS ct_util LABELS "unit")
