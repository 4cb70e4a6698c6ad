# Evaluation metrics: completion rate, mean ± std, tree UC / IN / APL, importance.
add_library(ct_metrics
  episode_metrics.cc
  interpretability.cc)
target_link_libraries(ct_metrics
  PUBLIC ct_source_tree absl::status absl::statusor
  PRIVATE absl::strings)
