add_library(ct_tree tree_model.cc tree_learner.cc export.cc history.cc path_region.cc diagnosis.cc counterfactual.cc
  csv_dataset.cc)
# The learner reproduces scikit-learn's floating-point order: no contraction into FMA.
set_source_files_properties(tree_learner.cc PROPERTIES COMPILE_OPTIONS "-ffp-contract=off;-O3")
target_link_libraries(ct_tree PUBLIC ct_util absl::status absl::statusor absl::strings nlohmann_json::nlohmann_json)
