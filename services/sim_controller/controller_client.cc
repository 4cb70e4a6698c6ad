#include "services/sim_controller/controller_client.h"

#include <algorithm>
#include <thread>

#include <nlohmann/json.hpp>

#include "absl/strings/str_cat.h"
#include "services/common/log_fields.h"
#include "services/common/rpc.h"
#include "services/common/server.h"

namespace concepttree::simctl {
namespace {

std::string Fields(const nlohmann::json& j) { return services::LogFields(j); }

bool PastWallDeadline(const google::protobuf::Timestamp& ts) {
  if (ts.seconds() == 0 && ts.nanos() == 0) return false;
  const int64_t now = std::chrono::duration_cast<std::chrono::nanoseconds>(
                          std::chrono::system_clock::now().time_since_epoch())
                          .count();
  return now > ts.seconds() * 1000000000 + ts.nanos();
}

}  // namespace

ControllerClient::ControllerClient(ControllerClientOptions options, RobotBackend* backend)
    : options_(std::move(options)),
      backend_(backend),
      stub_(v1::GatewayService::NewStub(services::MakeChannel(options_.gateway_address))) {}

ControllerClient::~ControllerClient() { Stop(); }

void ControllerClient::Log(const std::string& fields) const {
  if (options_.log) options_.log(fields);
}

void ControllerClient::Stop() {
  stop_ = true;
  std::lock_guard<std::mutex> lock(mu_);
  stop_reason_ = stop_reason_.empty() ? "controller shutting down" : stop_reason_;
  if (ctx_) ctx_->TryCancel();
  cv_.notify_all();
}

absl::Status ControllerClient::Run() {
  absl::Status last;
  while (!stop_) {
    last = RunSession();
    Log(Fields({{"event", "session_ended"}, {"robot_id", options_.robot_id},
                {"status", last.ok() ? "ok" : std::string(last.message())}}));
    if (!options_.reconnect || stop_) break;
    for (int waited = 0; waited < options_.reconnect_ms && !stop_; waited += 20)
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  return last;
}

bool ControllerClient::Write(const v1::ControllerSessionRequest& m) {
  if (backend_->Silent()) return true;  // fault injection: a hung controller
  std::lock_guard<std::mutex> lock(write_mu_);
  auto* s = stream_;
  return s != nullptr && s->Write(m);
}

void ControllerClient::Update(const std::string& id, v1::CommandState state, double progress,
                              const std::string& reason) {
  v1::ControllerSessionRequest m;
  auto* u = m.mutable_update();
  u->set_command_id(id);
  u->set_state(state);
  u->set_progress(progress);
  u->set_reason(reason);
  Write(m);
}

// Long by design: one controller session as the protocol's sequence (register, heartbeat,
// commands, e-stop acknowledgement, end) around one stream.
absl::Status ControllerClient::RunSession() {
  grpc::ClientContext ctx;
  std::unique_ptr<grpc::ClientReaderWriter<v1::ControllerSessionRequest, v1::ControllerSessionResponse>> stream;
  {
    std::lock_guard<std::mutex> lock(mu_);
    if (stop_) return absl::CancelledError("stopped");
    ctx_ = &ctx;
    session_over_ = false;
    work_.clear();
    running_command_.clear();
    stop_reason_.clear();
    last_sequence_ = 0;
  }
  stream = stub_->ControllerSession(&ctx);
  {
    std::lock_guard<std::mutex> lock(write_mu_);
    stream_ = stream.get();
  }
  auto forget = [&] {
    {
      std::lock_guard<std::mutex> lock(write_mu_);
      stream_ = nullptr;
    }
    std::lock_guard<std::mutex> lock(mu_);
    ctx_ = nullptr;
  };
  v1::ControllerSessionRequest reg;
  auto* r = reg.mutable_register_();
  r->set_robot_id(options_.robot_id);
  for (const auto& s : backend_->Skills()) r->add_skills(s);
  for (const auto& t : backend_->Tasks()) r->add_tasks(t);
  r->set_description(backend_->Description());
  r->set_heartbeat_ms(options_.heartbeat_ms);
  v1::ControllerSessionResponse in;
  if (!Write(reg) || !stream->Read(&in)) {
    forget();
    const grpc::Status st = stream->Finish();
    return services::FromGrpcStatus(st.ok() ? grpc::Status(grpc::StatusCode::UNAVAILABLE, "stream closed") : st,
                                    "gateway.ControllerSession");
  }
  if (!in.has_accepted()) {
    ctx.TryCancel();
    forget();
    stream->Finish();
    return absl::InternalError("the gateway's first message was not SessionAccepted");
  }
  ++sessions_;
  {
    std::lock_guard<std::mutex> lock(mu_);
    gateway_heartbeat_ms_ = in.accepted().heartbeat_ms() > 0 ? in.accepted().heartbeat_ms() : 1000;
    last_gateway_ = std::chrono::steady_clock::now();
  }
  Log(Fields({{"event", "session_accepted"}, {"robot_id", options_.robot_id},
              {"session_id", in.accepted().session_id()}}));
  std::thread executor([this] { Executor(); });
  std::thread beats([this] { Heartbeats(); });

  while (stream->Read(&in)) {
    std::lock_guard<std::mutex> lock(mu_);
    last_gateway_ = std::chrono::steady_clock::now();
    switch (in.kind_case()) {
      case v1::ControllerSessionResponse::kCommand:
        HandleCommand(in.command());
        break;
      case v1::ControllerSessionResponse::kCancel:
        if (in.cancel().command_id() == running_command_) {
          stop_reason_ = absl::StrCat("canceled: ", in.cancel().reason());
        } else {
          // Not started yet: drop it from the queue and report it canceled.
          for (auto it = work_.begin(); it != work_.end(); ++it)
            if (it->kind == Work::Kind::kCommand && it->command.command_id() == in.cancel().command_id()) {
              work_.erase(it);
              Update(in.cancel().command_id(), v1::COMMAND_STATE_CANCELED, 0,
                     absl::StrCat("canceled before start: ", in.cancel().reason()));
              break;
            }
        }
        break;
      case v1::ControllerSessionResponse::kEstop: {
        backend_->EStop(in.estop().reason());
        stop_reason_ = absl::StrCat("e-stop: ", in.estop().reason());
        for (const auto& w : work_)
          if (w.kind == Work::Kind::kCommand)
            Update(w.command.command_id(), v1::COMMAND_STATE_CANCELED, 0, stop_reason_);
        work_.erase(std::remove_if(work_.begin(), work_.end(),
                                   [](const Work& w) { return w.kind == Work::Kind::kCommand; }),
                    work_.end());
        Log(Fields({{"event", "estop"}, {"robot_id", options_.robot_id}, {"reason", in.estop().reason()}}));
        // The arm has stopped (EStop returns once it has): tell the gateway.
        v1::ControllerSessionRequest ack;
        ack.mutable_estop_ack()->set_estop_id(in.estop().estop_id());
        Write(ack);
        break;
      }
      case v1::ControllerSessionResponse::kBeginEpisode: {
        Work w{Work::Kind::kBegin, {}, in.begin_episode(), {}};
        work_.push_back(std::move(w));
        break;
      }
      case v1::ControllerSessionResponse::kEndEpisode: {
        Work w{Work::Kind::kEnd, {}, {}, in.end_episode()};
        work_.push_back(std::move(w));
        break;
      }
      default:
        break;  // heartbeat, or a kind this client does not know
    }
    cv_.notify_all();
  }
  {
    std::lock_guard<std::mutex> lock(mu_);
    session_over_ = true;
    if (stop_reason_.empty()) stop_reason_ = "gateway stream closed";
    cv_.notify_all();
  }
  executor.join();
  beats.join();
  forget();
  const grpc::Status st = stream->Finish();
  return services::FromGrpcStatus(st, "gateway.ControllerSession");
}

// mu_ held.
void ControllerClient::HandleCommand(const v1::SkillCommand& c) {
  if (!seen_commands_.insert(c.command_id()).second) {
    Log(Fields({{"event", "duplicate_command_ignored"}, {"command_id", c.command_id()}}));
    return;  // never executed twice
  }
  std::string refuse;
  if (c.sequence() <= last_sequence_)
    refuse = absl::StrCat("out of order: sequence ", c.sequence(), " after ", last_sequence_);
  else if (!running_command_.empty() ||
           std::any_of(work_.begin(), work_.end(), [](const Work& w) { return w.kind == Work::Kind::kCommand; }))
    refuse = absl::StrCat("busy with command ", running_command_.empty() ? "(queued)" : running_command_);
  else if (PastWallDeadline(c.deadline()))
    refuse = "deadline passed before the command arrived";
  last_sequence_ = std::max(last_sequence_, c.sequence());
  if (!refuse.empty()) {
    Update(c.command_id(), v1::COMMAND_STATE_ABORTED, 0, refuse);
    return;
  }
  Update(c.command_id(), v1::COMMAND_STATE_ACCEPTED, 0, "");
  Work w{Work::Kind::kCommand, c, {}, {}};
  work_.push_back(std::move(w));
}

void ControllerClient::Executor() {
  while (true) {
    Work w;
    {
      std::unique_lock<std::mutex> lock(mu_);
      cv_.wait(lock, [&] { return session_over_ || !work_.empty(); });
      if (session_over_) return;
      w = std::move(work_.front());
      work_.pop_front();
      if (w.kind == Work::Kind::kCommand) {
        running_command_ = w.command.command_id();
        stop_reason_.clear();
      }
    }
    switch (w.kind) {
      case Work::Kind::kBegin: {
        v1::ControllerSessionRequest m;
        *m.mutable_ready() = backend_->BeginEpisode(w.begin);
        Write(m);
        break;
      }
      case Work::Kind::kEnd:
        backend_->EndEpisode(w.end);
        break;
      case Work::Kind::kCommand: {
        const std::string id = w.command.command_id();
        Update(id, v1::COMMAND_STATE_EXECUTING, 0, "");
        auto stop = [this] {
          std::lock_guard<std::mutex> lock(mu_);
          return stop_reason_;
        };
        const SkillOutcome o = backend_->Execute(
            w.command, stop, [&](double p) { Update(id, v1::COMMAND_STATE_EXECUTING, p, ""); });
        v1::ControllerSessionRequest m;
        auto* u = m.mutable_update();
        u->set_command_id(id);
        u->set_state(o.state);
        u->set_progress(o.state == v1::COMMAND_STATE_SUCCEEDED ? 1.0 : 0.0);
        u->set_reason(o.reason);
        u->set_at_observation_pose(o.at_observation_pose);
        u->set_task_complete(o.task_complete);
        u->set_observation_sequence(o.observation_sequence);
        // Free before the final update goes out: the gateway answers it with the next
        // command at once, and that command must not find the arm "busy".
        {
          std::lock_guard<std::mutex> lock(mu_);
          running_command_.clear();
        }
        Write(m);
        Log(Fields({{"event", "command_done"}, {"command_id", id}, {"skill", w.command.skill()},
                    {"state", v1::CommandState_Name(o.state)}, {"reason", o.reason}}));
        break;
      }
    }
  }
}

void ControllerClient::Heartbeats() {
  auto next = std::chrono::steady_clock::now();
  while (true) {
    {
      std::unique_lock<std::mutex> lock(mu_);
      cv_.wait_until(lock, next, [&] { return session_over_; });
      if (session_over_) return;
      const auto silent = std::chrono::steady_clock::now() - last_gateway_;
      if (silent > std::chrono::milliseconds(3 * gateway_heartbeat_ms_)) {
        // The gateway is gone: stop the arm and reconnect.
        stop_reason_ = "gateway lost (no heartbeat)";
        Log(Fields({{"event", "gateway_lost"}, {"robot_id", options_.robot_id}}));
        if (ctx_) ctx_->TryCancel();
        return;
      }
    }
    next += std::chrono::milliseconds(options_.heartbeat_ms);
    v1::ControllerSessionRequest m;
    auto* hb = m.mutable_heartbeat();
    const int64_t ns = services::NowUnixNanos();
    hb->mutable_time()->set_seconds(ns / 1000000000);
    hb->mutable_time()->set_nanos(static_cast<int32_t>(ns % 1000000000));
    hb->set_at_observation_pose(backend_->AtObservationPose());
    Write(m);
  }
}

}  // namespace concepttree::simctl
