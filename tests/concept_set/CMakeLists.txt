ct_add_test(NAME concept_set_test SOURCES grammar_test.cc review_file_test.cc
  LIBS ct_concept_set ct_sim LABELS unit)
