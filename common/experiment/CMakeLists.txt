# ct_experiment: the offline experiment runner of issue 5 (the paper's evaluation protocol on
# the simulated kitchen): data collection with a feature cache, the compared methods,
# ablations, interpretability statistics, the intervention study, results.json / report.md
# and OpenCV plots; the VLM-policy baseline when an OpenAI-compatible endpoint is given.
add_library(ct_experiment data.cc
  feature_cache.cc seed_results.cc methods.cc experiment.cc seed_study.cc report.cc report_format.cc results_json.cc plots.cc paper.cc progress.cc
  vlm_policy_method.cc gating.cc report_gating.cc)
target_link_libraries(ct_experiment
  PUBLIC ct_sim ct_util ct_encoder ct_concept ct_linear ct_metrics ct_tree ct_pipeline Eigen3::Eigen
         absl::status absl::statusor nlohmann_json::nlohmann_json opencv_core
  PRIVATE ct_vlm ct_image absl::strings absl::str_format opencv_imgproc opencv_imgcodecs)
