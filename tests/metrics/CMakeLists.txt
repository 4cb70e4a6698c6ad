ct_add_test(NAME metrics_test
  SOURCES metrics_test.cc
  LIBS ct_metrics
  LABELS metrics unit)
