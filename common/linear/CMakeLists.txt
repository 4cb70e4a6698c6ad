# Sparse elastic-net multinomial logistic regression (glm-saga style).
add_library(ct_linear
  standardizer.cc
  sparse_linear.cc)
target_link_libraries(ct_linear
  PUBLIC ct_source_tree Eigen3::Eigen absl::status absl::statusor
  PRIVATE absl::strings)
