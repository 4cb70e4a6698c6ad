// gRPC handlers of concepttree.v1.IngestService over IngestEngine. Thread-safety: thread-safe.
#pragma once

#include "concepttree/v1/ingest.grpc.pb.h"
#include "services/ingest/ingest_core.h"

namespace concepttree::services {

class IngestServiceImpl final : public v1::IngestService::Service {
 public:
  explicit IngestServiceImpl(IngestEngine* engine) : engine_(engine) {}
  grpc::Status StreamFrames(grpc::ServerContext*, grpc::ServerReader<v1::StreamFramesRequest>*, v1::StreamFramesResponse*) override;
  grpc::Status GetLatestFrame(grpc::ServerContext*, const v1::GetLatestFrameRequest*, v1::GetLatestFrameResponse*) override;
  grpc::Status GetStats(grpc::ServerContext*, const v1::GetStatsRequest*, v1::GetStatsResponse*) override;

 private:
  IngestEngine* engine_;
};

}  // namespace concepttree::services
