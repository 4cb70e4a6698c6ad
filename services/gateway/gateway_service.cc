#include "services/gateway/gateway_service.h"

#include <mutex>
#include <optional>

#include "common/util/identifier.h"
#include "services/common/request_limits.h"
#include "services/common/log_fields.h"
#include "common/util/status_macros.h"
#include "services/common/rpc.h"
#include "services/common/security.h"
#include "services/common/server.h"
#include "services/gateway/outbound_queue.h"

namespace concepttree::services {

GatewayPeers MakeGrpcGatewayPeers(std::shared_ptr<v1::StoreService::StubInterface> store,
                                  std::shared_ptr<v1::IngestService::StubInterface> ingest,
                                  std::shared_ptr<v1::PolicyService::StubInterface> policy, int deadline_ms) {
  GatewayPeers p;
  using Store = v1::StoreService::StubInterface;
  p.get_skill_library = [store, deadline_ms](const std::string& task) -> absl::StatusOr<v1::SkillLibrary> {
    v1::GetSkillLibraryRequest req;
    req.set_task(task);
    ASSIGN_OR_RETURN(auto r, Call("store.GetSkillLibrary", deadline_ms, *store, &Store::GetSkillLibrary, req));
    return r.library();
  };
  p.create_episode = [store, deadline_ms](const v1::Episode& e) -> absl::StatusOr<v1::Episode> {
    v1::CreateEpisodeRequest req;
    *req.mutable_episode() = e;
    ASSIGN_OR_RETURN(auto r, Call("store.CreateEpisode", deadline_ms, *store, &Store::CreateEpisode, req));
    return r.episode();
  };
  p.put_override = [store, deadline_ms](const v1::Override& o) -> absl::StatusOr<v1::Override> {
    v1::PutOverrideRequest req;
    *req.mutable_record() = o;
    ASSIGN_OR_RETURN(auto r, Call("store.PutOverride", deadline_ms, *store, &Store::PutOverride, req));
    return r.record();
  };
  p.put_command = [store, deadline_ms](const v1::CommandResult& c) -> absl::StatusOr<v1::CommandResult> {
    v1::PutCommandRequest req;
    *req.mutable_command() = c;
    ASSIGN_OR_RETURN(auto r, Call("store.PutCommand", deadline_ms, *store, &Store::PutCommand, req));
    return r.command();
  };
  p.list_unresolved_commands = [store, deadline_ms]() -> absl::StatusOr<std::vector<v1::CommandResult>> {
    v1::ListCommandsRequest req;
    req.set_unresolved_only(true);
    ASSIGN_OR_RETURN(auto r, Call("store.ListCommands", deadline_ms, *store, &Store::ListCommands, req));
    return std::vector<v1::CommandResult>(r.commands().begin(), r.commands().end());
  };
  p.put_report = [store, deadline_ms](const v1::EpisodeReport& report) -> absl::StatusOr<v1::EpisodeReport> {
    v1::PutEpisodeReportRequest req;
    *req.mutable_report() = report;
    ASSIGN_OR_RETURN(auto r, Call("store.PutEpisodeReport", deadline_ms, *store, &Store::PutEpisodeReport, req));
    return r.report();
  };
  // Ingest holds the call for at most q.wait_ms (the runner asks for a slice of at most 250 ms):
  // the deadline is that plus a short margin.
  p.latest_frame = [ingest, deadline_ms](const v1::GetLatestFrameRequest& q) -> absl::StatusOr<v1::GetLatestFrameResponse> {
    const int ms = static_cast<int>(q.wait_ms()) + std::min(deadline_ms, 2000);
    return Call("ingest.GetLatestFrame", ms, *ingest, &v1::IngestService::StubInterface::GetLatestFrame, q);
  };
  p.predict = [policy, deadline_ms](const v1::PredictRequest& q) -> absl::StatusOr<v1::PredictResponse> {
    return Call("policy.Predict", deadline_ms, *policy, &v1::PolicyService::StubInterface::Predict, q);
  };
  return p;
}

namespace {

class SessionReactor;

// The core's handle on one stream. It outlives the reactor (the core may hold it after the
// stream ended); once detached every call is a no-op.
class ReactorLink final : public ControllerLink {
 public:
  explicit ReactorLink(SessionReactor* r) : reactor_(r) {}
  bool Send(const v1::ControllerSessionResponse& m, bool urgent) override;
  void Close(const absl::Status& s) override;
  void Detach() {
    std::lock_guard<std::mutex> lock(mu_);
    reactor_ = nullptr;
  }

 private:
  std::mutex mu_;
  SessionReactor* reactor_;
};

// One controller stream: reads go to the core in order; writes drain a queue one at a time
// (gRPC allows one outstanding write), an urgent message (e-stop) jumps the queue, and
// Finish waits for the write in flight.
class SessionReactor final : public grpc::ServerBidiReactor<v1::ControllerSessionRequest, v1::ControllerSessionResponse> {
 public:
  SessionReactor(GatewayCore* core, grpc::CallbackServerContext* ctx)
      : core_(core), ctx_(ctx), link_(std::make_shared<ReactorLink>(this)), peer_(ctx->peer()) {
    StartRead(&in_);
  }

  // At most this many messages wait for a controller that is not reading. Past it, nothing
  // more is queued (Send returns false): the command in flight fails, and the gateway's
  // heartbeat cannot go out, so the ticker drops the session. The stop is the exception: it
  // always goes to the front of the queue (OutboundQueue).
  static constexpr size_t kMaxQueued = 256;

  bool Enqueue(const v1::ControllerSessionResponse& m, bool urgent) {
    std::lock_guard<std::mutex> lock(mu_);
    if (finish_ || write_broken_) return false;
    const bool refused_before = queue_.refused();
    if (!queue_.Push(m, urgent)) {
      if (!refused_before)
        LogLine("gateway", LogFields({{"event", "controller_not_reading"}, {"peer", peer_}, {"queued", queue_.size()}}));
      return false;
    }
    PumpLocked();
    return true;
  }

  void RequestFinish(const grpc::Status& s) {
    std::lock_guard<std::mutex> lock(mu_);
    if (!finish_) finish_ = s;
    PumpLocked();
  }

  void OnReadDone(bool ok) override {
    const std::string session = Session();
    if (!ok) {
      // Half-close by the controller or a broken stream.
      if (!session.empty()) core_->Disconnect(session, "controller closed the stream");
      RequestFinish(grpc::Status::OK);
      return;
    }
    if (grpc::Status size = CheckRequestSize(in_); !size.ok()) {
      if (!session.empty()) core_->Disconnect(session, size.error_message());
      RequestFinish(size);
      return;
    }
    if (session.empty()) {
      if (in_.kind_case() != v1::ControllerSessionRequest::kRegister) {
        RequestFinish(grpc::Status(grpc::StatusCode::INVALID_ARGUMENT,
                                   "the first message of a controller session must be register"));
        return;
      }
      // A controller's certificate names its robot: it registers only as that robot.
      if (const absl::Status own = CheckRobotIsCaller(*ctx_, in_.register_().robot_id()); !own.ok()) {
        LogLine("gateway", LogFields({{"event", "security_denied"},
                                      {"method", "ControllerSession"},
                                      {"peer", peer_},
                                      {"reason", std::string(own.message())}}));
        RequestFinish(ToGrpcStatus(own));
        return;
      }
      auto s = core_->Register(in_.register_(), link_);
      if (!s.ok()) {
        LogLine("gateway", "\"event\":\"register_refused\",\"peer\":\"" + peer_ + "\",\"code\":" +
                               std::to_string(static_cast<int>(s.status().code())));
        RequestFinish(ToGrpcStatus(s.status()));
        return;
      }
      std::lock_guard<std::mutex> lock(mu_);
      session_ = *s;
    } else {
      const absl::Status st = core_->OnMessage(session, in_);
      if (!st.ok()) {
        core_->Disconnect(session, std::string(st.message()));
        RequestFinish(ToGrpcStatus(st));
        return;
      }
    }
    StartRead(&in_);
  }

  void OnWriteDone(bool ok) override {
    std::lock_guard<std::mutex> lock(mu_);
    writing_ = false;
    if (!ok) {
      write_broken_ = true;  // the stream is gone; nothing more will be written
      queue_.Clear();
    }
    PumpLocked();
  }

  void OnCancel() override {
    const std::string session = Session();
    if (!session.empty()) core_->Disconnect(session, "controller stream canceled");
    RequestFinish(grpc::Status(grpc::StatusCode::CANCELLED, "stream canceled"));
  }

  void OnDone() override {
    link_->Detach();
    const std::string session = Session();
    if (!session.empty()) core_->Disconnect(session, "controller stream ended");
    delete this;
  }

 private:
  std::string Session() {
    std::lock_guard<std::mutex> lock(mu_);
    return session_;
  }

  void PumpLocked() {
    if (finished_ || writing_) return;
    if (!queue_.empty() && !write_broken_) {
      current_ = *queue_.Pop();
      writing_ = true;
      StartWrite(&current_);
      return;
    }
    if (finish_) {
      finished_ = true;
      Finish(*finish_);
    }
  }

  GatewayCore* core_;
  grpc::CallbackServerContext* ctx_;  // gRPC keeps it until after OnDone
  std::shared_ptr<ReactorLink> link_;
  const std::string peer_;
  v1::ControllerSessionRequest in_;  // touched only by the read path (one read at a time)

  std::mutex mu_;
  std::string session_;
  OutboundQueue queue_{kMaxQueued};
  v1::ControllerSessionResponse current_;
  bool writing_ = false;
  bool write_broken_ = false;
  std::optional<grpc::Status> finish_;
  bool finished_ = false;
};

bool ReactorLink::Send(const v1::ControllerSessionResponse& m, bool urgent) {
  std::lock_guard<std::mutex> lock(mu_);
  return reactor_ != nullptr && reactor_->Enqueue(m, urgent);
}

void ReactorLink::Close(const absl::Status& s) {
  std::lock_guard<std::mutex> lock(mu_);
  if (reactor_) reactor_->RequestFinish(ToGrpcStatus(s));
}

template <typename T, typename U>
grpc::Status Reply(absl::StatusOr<T> r, U* out) {
  if (!r.ok()) return ToGrpcStatus(r.status());
  *out = std::move(*r);
  return grpc::Status::OK;
}

}  // namespace

grpc::ServerBidiReactor<v1::ControllerSessionRequest, v1::ControllerSessionResponse>* GatewayServiceImpl::ControllerSession(
    grpc::CallbackServerContext* ctx) {
  return new SessionReactor(core_, ctx);
}

grpc::Status GatewayServiceImpl::GetResult(grpc::ServerContext*, const v1::GetResultRequest* req,
                                           v1::GetResultResponse* out) {
  if (grpc::Status size = CheckRequestSize(*req); !size.ok()) return size;
  return Reply(core_->GetResult(req->command_id()), out->mutable_result());
}

grpc::Status GatewayServiceImpl::RunEpisode(grpc::ServerContext* ctx, const v1::RunEpisodeRequest* req,
                                            v1::RunEpisodeResponse* out) {
  if (grpc::Status size = CheckRequestSize(*req); !size.ok()) return size;
  return Reply(core_->RunEpisode(*req, [ctx] { return ctx->IsCancelled(); }), out->mutable_report());
}

grpc::Status GatewayServiceImpl::GetRunReport(grpc::ServerContext*, const v1::GetRunReportRequest* req,
                                                  v1::GetRunReportResponse* out) {
  if (grpc::Status size = CheckRequestSize(*req); !size.ok()) return size;
  return Reply(core_->GetEpisodeReport(req->episode_id()), out->mutable_report());
}

grpc::Status GatewayServiceImpl::AbortEpisode(grpc::ServerContext*, const v1::AbortEpisodeRequest* req,
                                              v1::AbortEpisodeResponse*) {
  if (grpc::Status size = CheckRequestSize(*req); !size.ok()) return size;
  return ToGrpcStatus(core_->AbortEpisode(req->episode_id(), req->reason()));
}

grpc::Status GatewayServiceImpl::Step(grpc::ServerContext* ctx, const v1::StepRequest* req, v1::StepResponse* out) {
  if (grpc::Status size = CheckRequestSize(*req); !size.ok()) return size;
  auto r = core_->Step(req->episode_id(), [ctx] { return ctx->IsCancelled(); });
  if (!r.ok()) return ToGrpcStatus(r.status());
  *out->mutable_outcome() = std::move(*r);
  return grpc::Status::OK;
}

// On a TLS gateway the operator of an action is the caller's certificate (security.h).
template <typename Request>
absl::StatusOr<Request> WithActingOperator(const grpc::ServerContext& ctx, const Request& req) {
  auto who = ActingOperator(ctx, req.operator_id());
  if (!who.ok()) return who.status();
  Request out = req;
  out.set_operator_id(*who);
  return out;
}

grpc::Status GatewayServiceImpl::Approve(grpc::ServerContext* ctx, const v1::ApproveRequest* req,
                                         v1::ApproveResponse* out) {
  if (grpc::Status size = CheckRequestSize(*req); !size.ok()) return size;
  auto r = WithActingOperator(*ctx, *req);
  if (!r.ok()) return ToGrpcStatus(r.status());
  return Reply(core_->Approve(*r), out);
}

grpc::Status GatewayServiceImpl::Override(grpc::ServerContext* ctx, const v1::OverrideRequest* req,
                                          v1::OverrideResponse* out) {
  if (grpc::Status size = CheckRequestSize(*req); !size.ok()) return size;
  auto r = WithActingOperator(*ctx, *req);
  if (!r.ok()) return ToGrpcStatus(r.status());
  return Reply(core_->Override(*r), out);
}

grpc::Status GatewayServiceImpl::Pause(grpc::ServerContext*, const v1::PauseRequest* req, v1::PauseResponse*) {
  if (grpc::Status size = CheckRequestSize(*req); !size.ok()) return size;
  if (req->episode_id().empty()) return ToGrpcStatus(absl::InvalidArgumentError("episode_id is required"));
  return ToGrpcStatus(core_->Pause(req->episode_id()));
}

grpc::Status GatewayServiceImpl::Resume(grpc::ServerContext*, const v1::ResumeRequest* req, v1::ResumeResponse*) {
  if (grpc::Status size = CheckRequestSize(*req); !size.ok()) return size;
  if (req->episode_id().empty()) return ToGrpcStatus(absl::InvalidArgumentError("episode_id is required"));
  return ToGrpcStatus(core_->Resume(req->episode_id()));
}

grpc::Status GatewayServiceImpl::EStop(grpc::ServerContext*, const v1::EStopRequest* req, v1::EStopResponse* out) {
  if (grpc::Status size = CheckRequestSize(*req); !size.ok()) return size;
  // The id is kept in the latch file: it must be an id (empty = every robot).
  if (!req->robot_id().empty())
    if (absl::Status s = util::CheckIdentifier("robot_id", req->robot_id()); !s.ok()) return ToGrpcStatus(s);
  out->set_canceled(core_->EStop(req->robot_id(), req->reason()));
  return grpc::Status::OK;
}

grpc::Status GatewayServiceImpl::ResetEStop(grpc::ServerContext* ctx, const v1::ResetEStopRequest* req,
                                            v1::ResetEStopResponse*) {
  if (grpc::Status size = CheckRequestSize(*req); !size.ok()) return size;
  auto r = WithActingOperator(*ctx, *req);
  if (!r.ok()) return ToGrpcStatus(r.status());
  return ToGrpcStatus(core_->ResetEStop(r->robot_id(), r->operator_id(), r->reason()));
}

grpc::Status GatewayServiceImpl::WatchEpisode(grpc::ServerContext* ctx, const v1::WatchEpisodeRequest* req,
                                              grpc::ServerWriter<v1::WatchEpisodeResponse>* writer) {
  if (grpc::Status size = CheckRequestSize(*req); !size.ok()) return size;
  return ToGrpcStatus(core_->Watch(
      *req,
      [writer](const v1::EpisodeEvent& ev) {
        v1::WatchEpisodeResponse item;
        *item.mutable_event() = ev;
        return writer->Write(item);
      },
      [ctx] { return ctx->IsCancelled(); }));
}

grpc::Status GatewayServiceImpl::ListRobots(grpc::ServerContext*, const v1::ListRobotsRequest*req,
                                            v1::ListRobotsResponse* out) {
  if (grpc::Status size = CheckRequestSize(*req); !size.ok()) return size;
  for (auto& r : core_->ListRobots()) *out->add_robots() = std::move(r);
  return grpc::Status::OK;
}

}  // namespace concepttree::services
