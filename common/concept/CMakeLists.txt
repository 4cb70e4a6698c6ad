# Concept layer (model + trainer), Eigen only.
add_library(ct_concept
  concept_layer.cc
  feature_transform.cc
  trainer.cc)
target_link_libraries(ct_concept
  PUBLIC Eigen3::Eigen absl::status absl::statusor
  PRIVATE absl::strings)
