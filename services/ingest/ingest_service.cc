#include "services/ingest/ingest_service.h"

#include "services/common/server.h"

namespace concepttree::services {

grpc::Status IngestServiceImpl::StreamFrames(grpc::ServerContext* ctx, grpc::ServerReader<v1::Frame>* reader,
                                             v1::StreamStats* out) {
  v1::Frame f;
  std::string robot, camera;
  while (reader->Read(&f)) {
    if (robot.empty()) {
      robot = f.robot_id();
      camera = f.camera_id().empty() ? "side" : f.camera_id();
    }
    // A bad frame is counted and skipped; the camera stream goes on.
    const absl::Status s = engine_->Accept(f);
    if (!s.ok()) LogLine("ingest", "\"event\":\"invalid_frame\",\"error\":\"" + std::string(s.message()).substr(0, 200) + "\"");
    if (ctx->IsCancelled()) break;
  }
  if (robot.empty()) return grpc::Status(grpc::StatusCode::INVALID_ARGUMENT, "stream carried no frames");
  engine_->CloseStream(robot, camera);
  *out = engine_->Stats(robot, camera);
  return grpc::Status::OK;
}

grpc::Status IngestServiceImpl::GetLatestFrame(grpc::ServerContext*, const v1::GetLatestFrameRequest* req,
                                               v1::Frame* out) {
  if (req->robot_id().empty()) return ToGrpcStatus(absl::InvalidArgumentError("robot_id is required"));
  auto f = engine_->Latest(req->robot_id(), req->camera_id(), req->max_age_ms(), req->min_sequence());
  if (!f.ok()) return ToGrpcStatus(f.status());
  *out = std::move(*f);
  return grpc::Status::OK;
}

grpc::Status IngestServiceImpl::GetStats(grpc::ServerContext*, const v1::GetStatsRequest*, v1::GetStatsResponse* out) {
  for (auto& s : engine_->AllStats()) *out->add_streams() = std::move(s);
  return grpc::Status::OK;
}

}  // namespace concepttree::services
