#include "common/util/hash.h"
#include "common/encoder/onnx_encoder.h"

#include <cmath>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <utility>
#include <vector>

#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "common/image/image.h"
#include "common/util/status_macros.h"
#include <opencv2/imgproc.hpp>

namespace concepttree::encoder {
namespace {


std::string FirstLine(const std::string& text) {
  const size_t nl = text.find('\n');
  return nl == std::string::npos ? text : text.substr(0, nl);
}

// "N x C x H x W" for error messages.
std::string ShapeString(const cv::Mat& m) {
  std::vector<int> dims(m.size.p, m.size.p + m.dims);
  return absl::StrJoin(dims, "x");
}

}  // namespace

std::vector<float> PoolFeatureMap(const float* map, int channels, int height, int width, bool pyramid) {
  std::vector<float> out;
  const int levels = pyramid ? 3 : 1;
  for (int g = 1; g <= levels; ++g) {
    for (int gy = 0; gy < g; ++gy) {
      for (int gx = 0; gx < g; ++gx) {
        // Cell rows [gy*H/g, (gy+1)*H/g), columns likewise; a cell has at least one pixel.
        const int y0 = gy * height / g, y1 = std::max(y0 + 1, (gy + 1) * height / g);
        const int x0 = gx * width / g, x1 = std::max(x0 + 1, (gx + 1) * width / g);
        const double area = static_cast<double>(y1 - y0) * (x1 - x0);
        for (int c = 0; c < channels; ++c) {
          const float* plane = map + static_cast<size_t>(c) * height * width;
          double sum = 0.0;
          for (int y = y0; y < y1; ++y)
            for (int x = x0; x < x1; ++x) sum += plane[static_cast<size_t>(y) * width + x];
          out.push_back(static_cast<float>(sum / area));
        }
      }
    }
  }
  return out;
}

std::string OnnxEncoder::LastFeatureMap() const {
  // One forward pass of a blank image with every layer as an output (OpenCV's static shape
  // inference is wrong for models with dynamic spatial sizes), then walk back in graph
  // order to the first 4-D map of at least 2x2 whose values are float (an int8 model's
  // quantised maps come as codes without their scale; its Dequantize layers give floats).
  const int s = input_size_;
  const std::vector<std::string> names = net_.getLayerNames();
  std::vector<cv::Mat> outs;
  try {
    const int shape[4] = {1, 3, s, s};
    net_.setInput(cv::Mat(4, shape, CV_32F, cv::Scalar(0)));
    net_.forward(outs, names);
  } catch (const cv::Exception&) {
    return "";
  }
  for (size_t i = std::min(names.size(), outs.size()); i-- > 0;) {
    const cv::Mat& m = outs[i];
    if (m.dims == 4 && m.size[2] >= 2 && m.size[3] >= 2 && m.depth() == CV_32F) return names[i];
  }
  return "";
}

// Long by design: loading, layer resolution and validation of one ONNX model, each failure with
// its own message.
absl::StatusOr<std::unique_ptr<OnnxEncoder>> OnnxEncoder::Create(const EncoderSpec& spec) {
  if (spec.model_path.empty()) {
    return absl::InvalidArgumentError(
        "EncoderSpec.model_path is empty: the onnx encoder needs the path of a .onnx file");
  }
  const int input_size = spec.input_size == 0 ? kOnnxDefaultInputSize : spec.input_size;
  if (input_size < 8 || input_size > 4096) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "EncoderSpec.input_size must be 0 (default %d) or in [8, 4096], got %d",
        kOnnxDefaultInputSize, spec.input_size));
  }
  for (const int extra : spec.extra_input_sizes) {
    if (extra < 8 || extra > 4096) {
      return absl::InvalidArgumentError(
          absl::StrFormat("EncoderSpec.extra_input_sizes must each be in [8, 4096], got %d", extra));
    }
  }
  if (!(spec.int8_output_scale >= 0.0f) || !std::isfinite(spec.int8_output_scale)) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "EncoderSpec.int8_output_scale must be 0 (unset) or positive, got %g",
        spec.int8_output_scale));
  }
  if (spec.max_batch < 1) {
    return absl::InvalidArgumentError(
        absl::StrFormat("EncoderSpec.max_batch must be >= 1, got %d", spec.max_batch));
  }
  for (int c = 0; c < 3; ++c) {
    if (!(spec.stddev[c] > 0.0f) || !std::isfinite(spec.mean[c])) {
      return absl::InvalidArgumentError(absl::StrFormat(
          "EncoderSpec normalisation for channel %d is invalid: mean=%g stddev=%g "
          "(stddev must be > 0)",
          c, spec.mean[c], spec.stddev[c]));
    }
  }

  std::error_code ec;
  const std::filesystem::path path(spec.model_path);
  if (!std::filesystem::is_regular_file(path, ec)) {
    return absl::NotFoundError(absl::StrFormat(
        "ONNX model file '%s' does not exist or is not a regular file (absolute path "
        "'%s')",
        spec.model_path, std::filesystem::absolute(path, ec).string()));
  }
  std::ifstream in(path, std::ios::binary);
  std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  if (!in.good() && !in.eof()) {
    return absl::UnavailableError(
        absl::StrFormat("could not read ONNX model file '%s'", spec.model_path));
  }
  if (bytes.empty()) {
    return absl::InvalidArgumentError(
        absl::StrFormat("ONNX model file '%s' is empty (0 bytes)", spec.model_path));
  }

  auto encoder = std::unique_ptr<OnnxEncoder>(new OnnxEncoder());
  encoder->spec_ = spec;
  encoder->input_size_ = input_size;
  encoder->input_sizes_ = {input_size};
  encoder->input_sizes_.insert(encoder->input_sizes_.end(), spec.extra_input_sizes.begin(),
                               spec.extra_input_sizes.end());
  try {
    encoder->net_ = cv::dnn::readNetFromONNX(bytes.data(), bytes.size());
  } catch (const cv::Exception& e) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "OpenCV %s could not load ONNX model '%s' (%d bytes): %s. If the model has "
        "Identity nodes on initialisers, fold them (scripts/export_resnet18.py)",
        CV_VERSION, spec.model_path, bytes.size(), FirstLine(e.what())));
  }
  if (encoder->net_.empty()) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "OpenCV %s loaded an empty network from ONNX model '%s' (%d bytes)", CV_VERSION,
        spec.model_path, bytes.size()));
  }
  encoder->net_.setPreferableBackend(cv::dnn::DNN_BACKEND_OPENCV);
  encoder->net_.setPreferableTarget(cv::dnn::DNN_TARGET_CPU);

  if (spec.output_layer == kNetworkOutput) {
    encoder->spec_.output_layer.clear();
  } else if (spec.output_layer.empty()) {
    encoder->spec_.output_layer = encoder->LastFeatureMap();
  } else if (encoder->net_.getLayerId(spec.output_layer) < 0) {
    const std::vector<std::string> names = encoder->net_.getLayerNames();
    const size_t shown = std::min<size_t>(names.size(), 8);
    const std::vector<std::string> tail(names.end() - static_cast<std::ptrdiff_t>(shown),
                                        names.end());
    return absl::InvalidArgumentError(absl::StrFormat(
        "output layer '%s' not found in ONNX model '%s' (%d layers; the last are: %s). "
        "OpenCV names layers 'onnx_node!<node name>' for named nodes",
        spec.output_layer, spec.model_path, names.size(), absl::StrJoin(tail, ", ")));
  }

  // Probe with a mid-grey image: validates the graph end to end and fixes dim.
  {
    const cv::Mat grey(input_size, input_size, CV_8UC3, cv::Scalar(128, 128, 128));
    std::vector<FeatureVector> probe;
    const absl::Status status = encoder->ForwardChunk({grey}, 0, 1, probe);
    if (!status.ok()) {
      if (absl::IsInvalidArgument(status)) return status;  // a configuration error
      return absl::FailedPreconditionError(absl::StrFormat(
          "ONNX model '%s' loaded but a test forward pass (1x3x%dx%d, output '%s') "
          "failed: %s",
          spec.model_path, input_size, input_size,
          encoder->output_layer(), status.message()));
    }
    encoder->dim_ = static_cast<int>(probe.front().values.size());
  }

  encoder->id_ = spec.id.empty() ? "onnx:" + path.stem().string() : spec.id;
  encoder->version_ = absl::StrFormat(
      "model=fnv1a64:%016x;input=%s;layer=%s;pool=%s;l2=%d;mean=%g,%g,%g;std=%g,%g,%g",
      util::Fnv1a64(bytes), encoder->InputSizesText(), encoder->output_layer(),
      std::string(PoolingName(spec.pooling)), spec.l2_normalize ? 1 : 0, spec.mean[0],
      spec.mean[1], spec.mean[2], spec.stddev[0], spec.stddev[1], spec.stddev[2]);
  if (spec.int8_output_scale > 0.0f) {
    absl::StrAppendFormat(&encoder->version_, ";int8=%.9g,%d", spec.int8_output_scale,
                          spec.int8_output_zero_point);
  }
  return encoder;
}

std::string OnnxEncoder::InputSizesText() const { return absl::StrJoin(input_sizes_, "+"); }

absl::Status OnnxEncoder::ForwardChunk(const std::vector<cv::Mat>& images, size_t begin,
                                       size_t end, std::vector<FeatureVector>& out) const {
  std::vector<std::vector<float>> features(end - begin);
  for (const int side : input_sizes_) RETURN_IF_ERROR(ForwardChunkAt(side, images, begin, end, features));
  for (std::vector<float>& values : features) {
    if (spec_.l2_normalize) L2NormalizeInPlace(values);
    FeatureVector f;
    f.encoder_id = id_;
    f.encoder_version = version_;
    f.values = std::move(values);
    out.push_back(std::move(f));
  }
  return absl::OkStatus();
}

// Long by design: one batch through the network: blob, forward, pooling, copy out.
absl::Status OnnxEncoder::ForwardChunkAt(int side, const std::vector<cv::Mat>& images, size_t begin,
                                         size_t end, std::vector<std::vector<float>>& features) const {
  const int n = static_cast<int>(end - begin);
  const int s = side;
  const int blob_shape[4] = {n, 3, s, s};
  cv::Mat blob(4, blob_shape, CV_32F);
  for (int i = 0; i < n; ++i) {
    ASSIGN_OR_RETURN(const cv::Mat resized,
                     image::ResizeSquare(images[begin + static_cast<size_t>(i)], s));
    for (int c = 0; c < 3; ++c) {
      const float scale = 1.0f / (255.0f * spec_.stddev[c]);
      const float shift = -spec_.mean[c] / spec_.stddev[c];
      float* plane = blob.ptr<float>(i, c);
      for (int y = 0; y < s; ++y) {
        const auto* row = resized.ptr<cv::Vec3b>(y);
        float* dst = plane + static_cast<ptrdiff_t>(y) * s;
        for (int x = 0; x < s; ++x) dst[x] = row[x][c] * scale + shift;
      }
    }
  }

  cv::Mat output;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    try {
      net_.setInput(blob);
      output = spec_.output_layer.empty() ? net_.forward() : net_.forward(spec_.output_layer);
    } catch (const cv::Exception& e) {
      return absl::InternalError(absl::StrFormat(
          "OpenCV dnn forward pass on a %dx3x%dx%d blob failed: %s", n, s, s,
          FirstLine(e.what())));
    }
    // forward() may return a view of the network's internal buffer.
    output = output.clone();
  }
  if (!output.empty() && output.depth() == CV_8S) {
    if (!(spec_.int8_output_scale > 0.0f)) {
      std::vector<std::string> dequantize;
      for (const std::string& name : net_.getLayerNames()) {
        if (net_.getLayer(net_.getLayerId(name))->type == "Dequantize") dequantize.push_back("'" + name + "'");
      }
      return absl::InvalidArgumentError(absl::StrFormat(
          "output '%s' holds quantised int8 codes (CV_8S, shape %s) and OpenCV does not "
          "expose their scale: set EncoderSpec.int8_output_scale / int8_output_zero_point "
          "(the producing node's y_scale / y_zero_point in the ONNX file, uint8 zero "
          "points shifted by -128) or choose a float layer; this model's Dequantize "
          "layers: %s",
          spec_.output_layer.empty() ? "<network output>" : spec_.output_layer,
          ShapeString(output), dequantize.empty() ? "none" : absl::StrJoin(dequantize, ", ")));
    }
    cv::Mat dequantized;
    output.convertTo(dequantized, CV_32F, spec_.int8_output_scale,
                     -static_cast<double>(spec_.int8_output_zero_point) * spec_.int8_output_scale);
    output = std::move(dequantized);
  }
  if (output.empty() || output.dims < 1 || output.size[0] != n || output.depth() != CV_32F) {
    return absl::InternalError(absl::StrFormat(
        "model output has shape %s and type %s for a batch of %d images; expected a "
        "float tensor with leading dimension %d (use max_batch=1 for models with a "
        "fixed batch size)",
        ShapeString(output), cv::typeToString(output.type()), n, n));
  }
  const size_t per_sample = output.total() / static_cast<size_t>(n);
  const bool map = output.dims == 4 && spec_.pooling != EncoderSpec::Pooling::kFlatten;
  const auto* data = output.ptr<float>();
  for (int i = 0; i < n; ++i) {
    const float* sample = data + static_cast<size_t>(i) * per_sample;
    std::vector<float> values;
    if (map) {
      values = PoolFeatureMap(sample, output.size[1], output.size[2], output.size[3],
                              spec_.pooling == EncoderSpec::Pooling::kPyramid);
    } else {
      values.assign(sample, sample + per_sample);
    }
    for (size_t k = 0; k < values.size(); ++k) {
      if (!std::isfinite(values[k])) {
        return absl::InternalError(absl::StrFormat(
            "model produced a non-finite feature value %g at index %d (input side %d, output shape %s)",
            values[k], k, s, ShapeString(output)));
      }
    }
    std::vector<float>& dst = features[static_cast<size_t>(i)];
    dst.insert(dst.end(), values.begin(), values.end());
  }
  return absl::OkStatus();
}

absl::StatusOr<FeatureVector> OnnxEncoder::Encode(const cv::Mat& rgb) const {
  RETURN_IF_ERROR(image::ValidateRgb8(rgb, "onnx encoder input"));
  std::vector<FeatureVector> out;
  RETURN_IF_ERROR(ForwardChunk({rgb}, 0, 1, out));
  return std::move(out.front());
}

absl::StatusOr<std::vector<FeatureVector>> OnnxEncoder::EncodeBatch(
    const std::vector<cv::Mat>& rgb_images) const {
  for (size_t i = 0; i < rgb_images.size(); ++i) {
    RETURN_IF_ERROR(image::ValidateRgb8(
        rgb_images[i], absl::StrFormat("image %d of %d in the batch", i, rgb_images.size())));
  }
  std::vector<FeatureVector> out;
  out.reserve(rgb_images.size());
  const size_t chunk = static_cast<size_t>(spec_.max_batch);
  for (size_t begin = 0; begin < rgb_images.size(); begin += chunk) {
    const size_t end = std::min(rgb_images.size(), begin + chunk);
    RETURN_IF_ERROR(ForwardChunk(rgb_images, begin, end, out));
  }
  return out;
}

}  // namespace concepttree::encoder
