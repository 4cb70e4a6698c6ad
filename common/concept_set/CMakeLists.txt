# ct_concept_set: the concept naming grammar (paper App. A.1) and the review file a person
# edits between an LLM's proposal and a frozen set. Knows no store, no service and no LLM.
add_library(ct_concept_set grammar.cc review_file.cc)
target_link_libraries(ct_concept_set
  PUBLIC ct_source_tree absl::status absl::statusor nlohmann_json::nlohmann_json
  PRIVATE absl::strings)
