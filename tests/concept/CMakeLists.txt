ct_add_test(NAME concept_layer_test
  SOURCES concept_layer_test.cc
  LIBS ct_concept
  LABELS concept unit)
ct_add_test(NAME concept_trainer_test
  SOURCES trainer_test.cc
  LIBS ct_concept
  LABELS concept unit)
ct_add_test(NAME feature_transform_test
  SOURCES feature_transform_test.cc
  LIBS ct_concept
  LABELS concept unit)
ct_add_test(NAME dense_kernels_test
  SOURCES dense_kernels_test.cc
  LIBS ct_concept
  LABELS concept unit)
ct_add_test(NAME concept_held_out_test
  SOURCES held_out_test.cc
  LIBS ct_concept
  LABELS concept unit)
