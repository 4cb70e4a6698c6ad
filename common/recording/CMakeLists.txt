# ct_recording: the episode directory (docs/EPISODE_FORMAT.md), the one format for simulated
# and recorded episodes. Knows no task catalogue and no simulator: the simulator converts its
# episodes to it (sim/episode_io.h) and the store imports it checked against its own tasks.
add_library(ct_recording episode_dir.cc json_fields.cc camera_recording.cc)
target_link_libraries(ct_recording
  PUBLIC ct_image absl::status absl::statusor nlohmann_json::nlohmann_json opencv_core
  PRIVATE ct_util absl::strings opencv_imgproc opencv_videoio)
