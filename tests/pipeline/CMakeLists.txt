ct_add_test(NAME pipeline_concept_tree_test SOURCES concept_tree_test.cc LIBS ct_pipeline LABELS "unit")
