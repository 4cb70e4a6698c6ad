// gRPC handlers of concepttree.v1.GatewayService over GatewayCore, and the peers that
// reach the store, the ingest service and the policy service.
//
//   GatewayCore core(options, MakeGrpcGatewayPeers(store, ingest, policy, deadline_ms));
//   GatewayServiceImpl impl(&core);
//   ASSIGN_OR_RETURN(auto host, ServiceHost::BuildAndStart(server_options, {&impl}));
//
// ControllerSession uses the callback API (one ServerBidiReactor per controller stream:
// reads feed the core, writes drain a queue in which an e-stop jumps ahead); the other
// methods are synchronous and thin. Thread-safety: thread-safe.
#pragma once

#include <memory>

#include "concepttree/v1/gateway.grpc.pb.h"
#include "concepttree/v1/ingest.grpc.pb.h"
#include "concepttree/v1/policy.grpc.pb.h"
#include "concepttree/v1/store.grpc.pb.h"
#include "services/gateway/gateway_core.h"

namespace concepttree::services {

GatewayPeers MakeGrpcGatewayPeers(std::shared_ptr<v1::StoreService::StubInterface> store,
                                  std::shared_ptr<v1::IngestService::StubInterface> ingest,
                                  std::shared_ptr<v1::PolicyService::StubInterface> policy, int deadline_ms);

class GatewayServiceImpl final
    : public v1::GatewayService::WithCallbackMethod_ControllerSession<v1::GatewayService::Service> {
 public:
  explicit GatewayServiceImpl(GatewayCore* core) : core_(core) {}

  grpc::ServerBidiReactor<v1::ControllerSessionRequest, v1::ControllerSessionResponse>* ControllerSession(
      grpc::CallbackServerContext* ctx) override;

  grpc::Status GetResult(grpc::ServerContext*, const v1::GetResultRequest*, v1::GetResultResponse*) override;
  grpc::Status RunEpisode(grpc::ServerContext*, const v1::RunEpisodeRequest*, v1::RunEpisodeResponse*) override;
  grpc::Status GetRunReport(grpc::ServerContext*, const v1::GetRunReportRequest*,
                                v1::GetRunReportResponse*) override;
  grpc::Status AbortEpisode(grpc::ServerContext*, const v1::AbortEpisodeRequest*, v1::AbortEpisodeResponse*) override;
  grpc::Status Step(grpc::ServerContext*, const v1::StepRequest*, v1::StepResponse*) override;
  grpc::Status Approve(grpc::ServerContext*, const v1::ApproveRequest*, v1::ApproveResponse*) override;
  grpc::Status Override(grpc::ServerContext*, const v1::OverrideRequest*, v1::OverrideResponse*) override;
  grpc::Status Pause(grpc::ServerContext*, const v1::PauseRequest*, v1::PauseResponse*) override;
  grpc::Status Resume(grpc::ServerContext*, const v1::ResumeRequest*, v1::ResumeResponse*) override;
  grpc::Status EStop(grpc::ServerContext*, const v1::EStopRequest*, v1::EStopResponse*) override;
  grpc::Status ResetEStop(grpc::ServerContext*, const v1::ResetEStopRequest*, v1::ResetEStopResponse*) override;
  grpc::Status WatchEpisode(grpc::ServerContext*, const v1::WatchEpisodeRequest*,
                            grpc::ServerWriter<v1::WatchEpisodeResponse>*) override;
  grpc::Status ListRobots(grpc::ServerContext*, const v1::ListRobotsRequest*, v1::ListRobotsResponse*) override;

 private:
  GatewayCore* core_;
};

}  // namespace concepttree::services
