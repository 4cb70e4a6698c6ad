ct_add_test(NAME recording_episode_dir_test SOURCES episode_dir_test.cc camera_recording_test.cc
  LIBS ct_recording ct_image ct_util nlohmann_json::nlohmann_json absl::strings opencv_imgcodecs opencv_imgproc
    opencv_videoio LABELS unit)
