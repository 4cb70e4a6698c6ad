#include "services/ingest/ingest_service.h"

#include "absl/strings/str_cat.h"
#include "services/common/request_limits.h"
#include "services/common/log_fields.h"
#include "services/common/security.h"
#include "services/common/server.h"

namespace concepttree::services {
namespace {
constexpr int64_t kMaxFrameWaitMs = 10000;  // GetLatestFrameRequest.wait_ms
}  // namespace

grpc::Status IngestServiceImpl::StreamFrames(grpc::ServerContext* ctx, grpc::ServerReader<v1::StreamFramesRequest>* reader,
                                             v1::StreamFramesResponse* out) {
  v1::StreamFramesRequest item;
  StreamCursor cursor;
  int64_t frames = 0;
  // A controller's certificate names its robot: it may stream only that robot's camera.
  const std::optional<PeerIdentity> caller = CallerIdentity(*ctx);
  while (reader->Read(&item)) {
    if (grpc::Status size = CheckRequestSize(item); !size.ok()) return size;
    const v1::Frame& f = item.frame();
    ++frames;
    if (caller && caller->role == Role::kController && f.robot_id() != caller->name) {
      const std::string why = absl::StrCat("controller ", caller->name, " may only stream its own robot's camera, not '",
                                           f.robot_id(), "'");
      LogLine("ingest", LogFields({{"event", "security_denied"}, {"method", "StreamFrames"}, {"reason", why}}));
      return grpc::Status(grpc::StatusCode::PERMISSION_DENIED, why);
    }
    // A bad frame is counted and skipped; the camera stream goes on.
    const absl::Status s = engine_->Accept(f, cursor);
    if (!s.ok())
      LogLine("ingest", LogFields({{"event", "invalid_frame"}, {"error", std::string(s.message()).substr(0, 300)}}));
    if (ctx->IsCancelled()) break;
  }
  if (frames == 0) return grpc::Status(grpc::StatusCode::INVALID_ARGUMENT, "stream carried no frames");
  if (!cursor.started)
    return grpc::Status(grpc::StatusCode::INVALID_ARGUMENT,
                        absl::StrCat("none of the stream's ", frames, " frames was valid (see the ingest log)"));
  engine_->CloseStream(cursor.robot, cursor.camera);
  *out->mutable_stats() = engine_->Stats(cursor.robot, cursor.camera);
  return grpc::Status::OK;
}

grpc::Status IngestServiceImpl::GetLatestFrame(grpc::ServerContext* ctx, const v1::GetLatestFrameRequest* req,
                                               v1::GetLatestFrameResponse* out) {
  if (grpc::Status size = CheckRequestSize(*req); !size.ok()) return size;
  if (req->robot_id().empty()) return ToGrpcStatus(absl::InvalidArgumentError("robot_id is required"));
  if (req->max_age_ms() < 0 || req->min_sequence() < 0 || req->wait_ms() < 0 || req->stored_wait_ms() < 0)
    return ToGrpcStatus(
        absl::InvalidArgumentError("max_age_ms, min_sequence, wait_ms and stored_wait_ms must not be negative"));
  if (req->wait_ms() > kMaxFrameWaitMs)
    return ToGrpcStatus(absl::InvalidArgumentError(
        absl::StrCat("wait_ms ", req->wait_ms(), " is above the limit of ", kMaxFrameWaitMs, " ms")));
  auto f = engine_->Latest(*req, [ctx] { return ctx->IsCancelled(); });
  if (!f.ok()) return ToGrpcStatus(f.status());
  *out = std::move(*f);
  return grpc::Status::OK;
}

grpc::Status IngestServiceImpl::GetStats(grpc::ServerContext*, const v1::GetStatsRequest*req, v1::GetStatsResponse* out) {
  if (grpc::Status size = CheckRequestSize(*req); !size.ok()) return size;
  for (auto& s : engine_->AllStats()) *out->add_streams() = std::move(s);
  return grpc::Status::OK;
}

}  // namespace concepttree::services
