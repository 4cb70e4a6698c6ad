// The fixed visual encoder phi of the paper (Sec. 3.1): RGB frame -> feature
// vector h. Two kinds: "classic" (training-free OpenCV features, 512-d, the
// product's embedded default) and "onnx" (any ONNX image model through OpenCV
// dnn, e.g. ResNet-18 exported by scripts/export_resnet18.py).
//
// Input images are cv::Mat CV_8UC3 in RGB ORDER (see common/image/image.h);
// any size is accepted and resized internally to the encoder's square input
// (a non-square image is squashed, not cropped: run image::Preprocess first,
// as the services do, to get the paper's centre crop).
//
// Usage:
//   encoder::EncoderSpec spec;              // kind "classic" by default
//   ASSIGN_OR_RETURN(std::unique_ptr<encoder::Encoder> enc,
//                    encoder::CreateEncoder(spec));
//   ASSIGN_OR_RETURN(encoder::FeatureVector h, enc->Encode(frame.image));
//   // h.values.size() == enc->dim(); h.encoder_id / h.encoder_version say
//   // which encoder made it (a model trained on one encoder's features must
//   // refuse another's).
//
//   spec.kind = "onnx";
//   spec.model_path = "models/resnet18_features.onnx";   // 512-d output
//
// Thread-safety: Encode / EncodeBatch / accessors are const and safe to call
// concurrently on one encoder. The ONNX encoder serialises forward passes on
// an internal mutex (cv::dnn::Net is not reentrant): create one encoder per
// thread for parallel throughput.
#pragma once

#include <array>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include <opencv2/core.hpp>

namespace concepttree::encoder {

struct FeatureVector {
  std::vector<float> values;
  std::string encoder_id;       // Encoder::id() of the producer
  std::string encoder_version;  // Encoder::version() of the producer
};

inline constexpr std::string_view kClassicKind = "classic";
inline constexpr std::string_view kOnnxKind = "onnx";
// EncoderSpec::output_layer value that selects the network output.
inline constexpr std::string_view kNetworkOutput = "<output>";

struct EncoderSpec {
  // "classic" or "onnx".
  std::string kind = std::string(kClassicKind);

  // --- onnx only -----------------------------------------------------------
  // Path of the .onnx file.
  std::string model_path;
  // Square input side fed to the network; 0 = the kind's default (224 for
  // onnx). The classic encoder always works at 256x256 and accepts only 0 or
  // 256 here.
  int input_size = 0;
  // --- onnx only: more input sides, each a forward pass of the whole image at that side
  // whose pooled features are appended to those of input_size (a multi-scale read: a finer
  // map for small objects beside the coarse one). Empty = one scale. Each in [8, 4096].
  std::vector<int> extra_input_sizes;
  // Layer whose output is the feature. Empty = the last 4-D float feature map with a
  // spatial extent of at least 2x2 (for a CNN classifier: the last convolutional block
  // before global pooling), or the network output when there is none; kNetworkOutput =
  // the network output. OpenCV 4.6 names ONNX layers "onnx_node!<node name>" when the node
  // has a name, e.g. "onnx_node!627_DequantizeLinear" for MobileNetV2-int8's 1280x7x7 map.
  std::string output_layer;
  // What happens to a 4-D output (N x C x H x W): kPyramid = channel means over the whole
  // map and over the cells of a 2x2 and a 3x3 grid (14·C values: where things are, not only
  // what is there), kGlobal = channel means (C), kFlatten = every value (C·H·W).
  enum class Pooling { kPyramid, kGlobal, kFlatten };
  Pooling pooling = Pooling::kPyramid;
  // Quantised models: OpenCV 4.6 returns some layers of an int8 (QLinear*)
  // model as int8 codes (CV_8S) and does not expose their scale. Set the
  // scale > 0 to dequantise them as (code - zero_point) * scale; the values
  // are the producing node's y_scale / y_zero_point in the ONNX file, with a
  // uint8 zero point shifted by -128 (OpenCV runs uint8 models as int8).
  // With scale 0 an int8 output is rejected at creation.
  float int8_output_scale = 0.0f;
  int int8_output_zero_point = 0;
  // Scale each feature vector to unit L2 norm.
  bool l2_normalize = false;
  // Per-channel normalisation in RGB order applied to pixel/255.
  // Defaults: ImageNet mean / std.
  std::array<float, 3> mean = {0.485f, 0.456f, 0.406f};
  std::array<float, 3> stddev = {0.229f, 0.224f, 0.225f};
  // Images per forward pass in EncodeBatch. 1 is safe for models exported
  // with a fixed batch dimension; larger values need a batch-dynamic model.
  int max_batch = 1;
  // Identifier reported by id(); empty = "onnx:<file stem>".
  std::string id;
};

class Encoder {
 public:
  virtual ~Encoder() = default;

  // Stable name of the encoder ("classic", "onnx:resnet18").
  virtual const std::string& id() const = 0;
  // Changes whenever the same input would give a different feature vector
  // (feature definition, model bytes, preprocessing, output layer).
  virtual const std::string& version() const = 0;
  // Length of every FeatureVector::values this encoder returns.
  virtual int dim() const = 0;
  // The network layer the features come from (ONNX encoders; empty otherwise).
  virtual std::string output_layer() const { return ""; }

  // InvalidArgument if `rgb` is not a non-empty CV_8UC3 image.
  virtual absl::StatusOr<FeatureVector> Encode(const cv::Mat& rgb) const = 0;

  // Same result as calling Encode on each image (the default does exactly
  // that); fails on the first invalid image, naming its index.
  virtual absl::StatusOr<std::vector<FeatureVector>> EncodeBatch(
      const std::vector<cv::Mat>& rgb_images) const;
};

// Builds the encoder described by `spec`. InvalidArgument for an unknown kind
// or inconsistent options, NotFound for a missing model file, and the ONNX
// encoder's load errors (see onnx_encoder.h).
absl::StatusOr<std::unique_ptr<Encoder>> CreateEncoder(const EncoderSpec& spec);

// "pyramid", "global", "flatten" and back; ParsePooling names the valid values on error.
std::string_view PoolingName(EncoderSpec::Pooling p);
absl::StatusOr<EncoderSpec::Pooling> ParsePooling(std::string_view name);

// Scales `values` to unit L2 norm in place; leaves an all-zero vector as is.
void L2NormalizeInPlace(std::vector<float>& values);

}  // namespace concepttree::encoder
