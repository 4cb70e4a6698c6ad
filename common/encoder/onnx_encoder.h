// Encoder backed by any ONNX image model, run with OpenCV's dnn module
// (cv::dnn::readNetFromONNX, CPU backend).
//
// Preprocessing: the CV_8UC3 RGB image is resized to input_size x input_size (and to each of
// EncoderSpec::extra_input_sizes, one forward pass each, their pooled features appended)
// (INTER_AREA when shrinking, INTER_LINEAR when enlarging), scaled to [0, 1],
// normalised per RGB channel with spec.mean / spec.stddev (ImageNet by
// default) and laid out as an NCHW float blob in RGB channel order. The
// feature is the output of spec.output_layer (or the network output), with
// a 4-D output pooled (EncoderSpec::Pooling: a 1x1 + 2x2 + 3x3 pyramid of channel means by
// default, global means, or flattened), then optionally L2-normalised. With no output layer
// given, the features come from the last float 4-D map of at least 2x2 (any CNN's last
// convolutional block).
//
// Usage:
//   EncoderSpec spec;
//   spec.kind = "onnx";
//   spec.model_path = "models/resnet18_features.onnx";  // scripts/export_resnet18.py
//   ASSIGN_OR_RETURN(std::unique_ptr<OnnxEncoder> enc, OnnxEncoder::Create(spec));
//   ASSIGN_OR_RETURN(FeatureVector h, enc->Encode(rgb));  // enc->dim() == 512
//
//   // The int8 MobileNetV2 of shared/models: penultimate 1280-d features as
//   // the float (dequantised) last feature map, pooled here:
//   spec.model_path = "mobilenetv2-12-int8.onnx";
//   spec.output_layer = "onnx_node!627_DequantizeLinear";  // 1x1280x7x7 float
//   // or the int8 Reshape_103 (1x1280 int8 codes) with its scale:
//   //   spec.output_layer = "onnx_node!Reshape_103";
//   //   spec.int8_output_scale = 0.019110054f; spec.int8_output_zero_point = -128;
//
// Create fails with NotFound when the file is missing, InvalidArgument when
// OpenCV cannot parse the model, when the output layer does not exist (the
// message lists the last layer names) or when the options are inconsistent,
// when the output is int8 without EncoderSpec::int8_output_scale,
// and FailedPrecondition when a forward pass with a blank image fails
// (shape / operator problems surface here rather than on the first frame).
//
// Thread-safety: Encode / EncodeBatch are safe to call concurrently; forward
// passes are serialised on an internal mutex.
#pragma once

#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "common/encoder/encoder.h"
#include <opencv2/dnn.hpp>

namespace concepttree::encoder {

// The side an ONNX model reads when EncoderSpec::input_size is 0. 448, twice the nominal 224
// of ImageNet CNNs: measured on the full protocol with MobileNetV2 (docs/RESULTS.md item 8),
// the finer last map (14x14) reads the small objects and liquids the 7x7 one misses —
// ConceptTree with history +29 / -2 / +12 / +3 points on Fruits-Snacks / Heat-Bread / Cola /
// Coffee (Heat-Bread within its seed spread) — at four times the encoding cost. A model with
// a fixed 224 input needs --onnx-input-size 224.
inline constexpr int kOnnxDefaultInputSize = 448;
// The side of a model file whose EncoderInfo.input_size is 0: such files were written when
// the default was 224 and did not record it.
inline constexpr int kOnnxInputSizeOfUnrecordedModels = 224;

// Channel means of a C x H x W map (row-major planes): the whole map, then with `pyramid`
// the 4 cells of a 2x2 grid and the 9 of a 3x3 grid, row by row; each part C values.
std::vector<float> PoolFeatureMap(const float* map, int channels, int height, int width, bool pyramid);

class OnnxEncoder final : public Encoder {
 public:
  static absl::StatusOr<std::unique_ptr<OnnxEncoder>> Create(const EncoderSpec& spec);

  const std::string& id() const override { return id_; }
  const std::string& version() const override { return version_; }
  int dim() const override { return dim_; }
  int input_size() const { return input_size_; }
  // The layer the features come from (resolved when EncoderSpec::output_layer was empty);
  // kNetworkOutput for the network output.
  std::string output_layer() const override {
    return spec_.output_layer.empty() ? std::string(kNetworkOutput) : spec_.output_layer;
  }

  absl::StatusOr<FeatureVector> Encode(const cv::Mat& rgb) const override;
  absl::StatusOr<std::vector<FeatureVector>> EncodeBatch(
      const std::vector<cv::Mat>& rgb_images) const override;

 private:
  OnnxEncoder() = default;

  // The last float 4-D map of at least 2x2 (see EncoderSpec::output_layer), "" if none.
  std::string LastFeatureMap() const;
  // Runs one forward pass per input side over already validated images; appends results.
  absl::Status ForwardChunk(const std::vector<cv::Mat>& images, size_t begin, size_t end,
                            std::vector<FeatureVector>& out) const;
  // One forward pass at `side`; appends each image's pooled features to features[i - begin].
  absl::Status ForwardChunkAt(int side, const std::vector<cv::Mat>& images, size_t begin, size_t end,
                              std::vector<std::vector<float>>& features) const;
  // "224" or "224+448": the input sides, as the version string records them.
  std::string InputSizesText() const;

  EncoderSpec spec_;
  int input_size_ = kOnnxDefaultInputSize;
  std::vector<int> input_sizes_;  // input_size_, then EncoderSpec::extra_input_sizes
  int dim_ = 0;
  std::string id_;
  std::string version_;
  mutable std::mutex mutex_;
  mutable cv::dnn::Net net_;  // guarded by mutex_
};

}  // namespace concepttree::encoder
