# ct_encoder: the fixed visual encoder phi (interface, factory, the classic
# OpenCV-feature encoder and the ONNX encoder on OpenCV dnn).
add_library(ct_encoder
  encoder.cc encoder.h
  classic_encoder.cc classic_encoder.h
  onnx_encoder.cc onnx_encoder.h)
target_link_libraries(ct_encoder
  PUBLIC ct_image absl::status absl::statusor opencv_core opencv_dnn
  PRIVATE absl::strings absl::str_format opencv_imgproc)
