#include "services/common/request_limits.h"

#include <map>

#include "absl/strings/str_cat.h"

namespace concepttree::services {
namespace {
constexpr size_t kMiB = 1 << 20;
}  // namespace

const std::map<std::string, size_t>& LargerRequestSizeLimits() {
  static const auto* limits = new std::map<std::string, size_t>{
      // bulk: a model file (ONNX-sized concept layers), a batch of cached features, batched inference
      {"concepttree.v1.PutModelRequest", 64 * kMiB},
      {"concepttree.v1.PutFeaturesRequest", 64 * kMiB},
      {"concepttree.v1.InferBatchRequest", 64 * kMiB},
      // one frame (an 8-bit image of at most 4 MP, encoded or raw) or one window's labels
      {"concepttree.v1.PutFrameRequest", 16 * kMiB},
      {"concepttree.v1.StreamFramesRequest", 16 * kMiB},
      {"concepttree.v1.ControllerSessionRequest", 16 * kMiB},
      {"concepttree.v1.InferRequest", 16 * kMiB},
      {"concepttree.v1.PredictRequest", 16 * kMiB},
      {"concepttree.v1.PutLabelsRequest", 16 * kMiB},
      {"concepttree.v1.PutLabelAnswerRequest", 16 * kMiB},
  };
  return *limits;
}

size_t RequestSizeLimit(const std::string& request_type) {
  const auto it = LargerRequestSizeLimits().find(request_type);
  return it == LargerRequestSizeLimits().end() ? kDefaultRequestSizeLimit : it->second;
}

grpc::Status CheckRequestSize(const google::protobuf::Message& request) {
  const std::string& type = request.GetDescriptor()->full_name();
  const size_t size = request.ByteSizeLong();
  const size_t limit = RequestSizeLimit(type);
  if (size <= limit) return grpc::Status::OK;
  return grpc::Status(grpc::StatusCode::RESOURCE_EXHAUSTED,
                      absl::StrCat(type, " is ", size, " bytes; this RPC takes at most ", limit / kMiB, " MiB"));
}

}  // namespace concepttree::services
