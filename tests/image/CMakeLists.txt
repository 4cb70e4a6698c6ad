ct_add_test(NAME image_test
  SOURCES image_test.cc
  LIBS ct_image absl::strings opencv_imgcodecs opencv_imgproc
  LABELS unit)
