# ct_sim: the simulated kitchen (the embedded default, DESIGN.md §3): the paper's four tasks,
# typed scene state with skill preconditions/effects, scene geometry per frame, concept
# ground truth with visibility, an OpenCV renderer, simulated VLM / similarity annotators,
# in-memory episodes, a live Kitchen for a simulated controller, and its episodes in the
# episode directory (the format itself is ct_recording's).
add_library(ct_sim
  task.cc state.cc variation.cc scene.cc scene_motion.cc concepts.cc draw.cc render.cc
  annotator.cc episode.cc episode_io.cc)
target_link_libraries(ct_sim
  PUBLIC ct_image ct_recording ct_util absl::status absl::statusor nlohmann_json::nlohmann_json opencv_core
  PRIVATE absl::strings absl::str_format opencv_imgproc)
# The renderer's inner loops are hot (a few ms per frame): optimise even in Debug builds.
set_source_files_properties(draw.cc render.cc PROPERTIES COMPILE_OPTIONS "-O2")
# The tasks as protobuf messages, for the store and the clients (ct_sim itself has no protos).
add_library(ct_sim_proto task_proto.cc)
target_link_libraries(ct_sim_proto PUBLIC ct_sim ct_proto)
