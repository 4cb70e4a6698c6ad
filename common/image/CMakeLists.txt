# ct_image: decode / validate / encode RGB images and the paper's centre-crop +
# resize preprocessing. All images are cv::Mat CV_8UC3 in RGB order.
add_library(ct_image image.cc image.h augment.cc augment.h)
target_link_libraries(ct_image
  PUBLIC ct_source_tree absl::status absl::statusor opencv_core
  PRIVATE absl::strings absl::str_format opencv_imgproc opencv_imgcodecs)
