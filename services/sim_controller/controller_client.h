// The controller side of the gateway protocol, for any RobotBackend: one bidirectional
// stream to the gateway, registration, heartbeats both ways, commands executed one at a
// time in order with ACCEPTED / EXECUTING / final updates, cancel and e-stop handled on the
// stream, reconnect after a lost session. The simulated controller uses it with SimCell; a
// bridge beside libfranka would use it with its own backend (docs/ROBOT.md).
//
//   ControllerClient client({.gateway_address = "127.0.0.1:50056", .robot_id = "panda-1"}, &cell);
//   std::thread t([&] { client.Run(); });   // until Stop()
//   ...
//   client.Stop(); t.join();
//
// Defence in depth against a faulty gateway: a command id seen before is never executed
// again, a sequence number not above the previous one is answered ABORTED (out of order),
// a command that arrives while another runs or after its deadline is ABORTED.
// If the gateway is silent for three of its heartbeat intervals, the running skill is
// stopped and the client reconnects.
//
// Thread-safety: Run on one thread; Stop from any.
#pragma once

#include <atomic>
#include <condition_variable>
#include <deque>
#include <functional>
#include <memory>
#include <mutex>
#include <set>
#include <string>

#include "absl/status/status.h"
#include "concepttree/v1/gateway.grpc.pb.h"
#include "services/sim_controller/robot_backend.h"

namespace concepttree::simctl {

struct ControllerClientOptions {
  std::string gateway_address = "127.0.0.1:50056";
  std::string robot_id = "panda-1";
  int heartbeat_ms = 500;
  // Reconnect after a session ends (false: Run returns after the first session).
  bool reconnect = true;
  int reconnect_ms = 1000;
  std::function<void(const std::string& json_fields)> log;
};

class ControllerClient {
 public:
  ControllerClient(ControllerClientOptions options, RobotBackend* backend);
  ~ControllerClient();

  // Runs sessions until Stop(). Returns the last session's status.
  absl::Status Run();
  void Stop();
  // Sessions that were accepted so far.
  int sessions() const { return sessions_; }

 private:
  struct Work {
    enum class Kind { kCommand, kBegin, kEnd } kind;
    v1::SkillCommand command;
    v1::EpisodeBegin begin;
    v1::EpisodeEnd end;
  };
  absl::Status RunSession();
  void Executor();
  void Heartbeats();
  bool Write(const v1::ControllerSessionRequest& m);
  void Update(const std::string& command_id, v1::CommandState state, double progress, const std::string& reason);
  void Log(const std::string& fields) const;
  void HandleCommand(const v1::SkillCommand& c);

  const ControllerClientOptions options_;
  RobotBackend* const backend_;
  std::unique_ptr<v1::GatewayService::Stub> stub_;
  std::atomic<bool> stop_{false};
  std::atomic<int> sessions_{0};

  std::mutex mu_;  // session state below
  std::condition_variable cv_;
  grpc::ClientContext* ctx_ = nullptr;
  grpc::ClientReaderWriter<v1::ControllerSessionRequest, v1::ControllerSessionResponse>* stream_ = nullptr;
  bool session_over_ = false;
  std::deque<Work> work_;
  std::string running_command_;
  std::string stop_reason_;  // for the running command
  int64_t last_sequence_ = 0;
  std::set<std::string> seen_commands_;
  int gateway_heartbeat_ms_ = 1000;
  std::chrono::steady_clock::time_point last_gateway_;
  std::mutex write_mu_;
};

}  // namespace concepttree::simctl
