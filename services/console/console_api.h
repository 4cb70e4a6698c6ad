// The operator console's JSON API (docs/CONSOLE.md): each call is one or a few gRPC calls to the
// gateway, the store or the policy service with the console's own credentials, so the RPCs'
// roles apply unchanged (a console whose certificate is a viewer's gets 403 for every action).
// Protos go out as JSON (protobuf's JSON mapping, field names in lowerCamelCase).
//
//   ConsoleApi api(gateway_channel, store_channel, policy_channel, 10000);
//   ConsoleReply r = api.Robots();             // {"robots": [...]}
//   ConsoleReply a = api.Approve("ep-1", "d-3", "alice");
//
// Thread-safety: every method may run on several threads at once (stubs are thread-safe).
#pragma once

#include <map>
#include <memory>
#include <string>

#include <grpcpp/grpcpp.h>

#include "concepttree/v1/gateway.grpc.pb.h"
#include "concepttree/v1/policy.grpc.pb.h"
#include "concepttree/v1/store.grpc.pb.h"

namespace concepttree::console {

struct ConsoleReply {
  int http_status = 200;
  std::string body;                              // JSON, or the bytes of `content_type`
  std::string content_type = "application/json";
};

// A reply for a failed call: the gRPC code as an HTTP status (400, 401, 403, 404, 409, 429, 503,
// 504, else 500) and {"error": message, "code": "INVALID_ARGUMENT"}.
ConsoleReply ErrorReply(const grpc::Status& status);

using Query = std::map<std::string, std::string>;

class ConsoleApi {
 public:
  ConsoleApi(std::shared_ptr<grpc::Channel> gateway, std::shared_ptr<grpc::Channel> store,
             std::shared_ptr<grpc::Channel> policy, int deadline_ms);

  ConsoleReply Robots();
  ConsoleReply Report(const std::string& episode_id);
  // The episode's events after `after_sequence` that the gateway still keeps (a bounded read
  // of WatchEpisode: what arrives within `wait_ms`).
  ConsoleReply Events(const std::string& episode_id, int64_t after_sequence, int wait_ms);
  ConsoleReply Decision(const std::string& decision_id);
  ConsoleReply FramePng(int64_t frame_id);
  ConsoleReply Tree(const std::string& task, const std::string& model_version);
  // Query keys: episode, robot, model, skill, expected, concept, mismatch (1), intervened
  // (yes / no), limit.
  ConsoleReply Audit(const Query& q);
  ConsoleReply Diagnose(const std::string& decision_id, const std::string& expected_skill);
  ConsoleReply Counterfactual(const std::string& decision_id, const std::string& skill);
  // `edits`: concept=value pairs, "prev_" for the history copy.
  ConsoleReply Intervene(const std::string& decision_id, const Query& edits, const std::string& operator_id);

  ConsoleReply Approve(const std::string& episode_id, const std::string& decision_id, const std::string& operator_id);
  ConsoleReply Override(const std::string& episode_id, const std::string& decision_id, const std::string& skill,
                        const std::string& reason, const std::string& operator_id);
  // action: pause, resume, step, abort.
  ConsoleReply Control(const std::string& episode_id, const std::string& action, const std::string& operator_id);
  ConsoleReply EStop(const std::string& robot_id, const std::string& reason, const std::string& operator_id);
  ConsoleReply ResetEStop(const std::string& robot_id, const std::string& reason, const std::string& operator_id);

 private:
  std::unique_ptr<v1::GatewayService::Stub> gateway_;
  std::unique_ptr<v1::StoreService::Stub> store_;
  std::unique_ptr<v1::PolicyService::Stub> policy_;
  int deadline_ms_;
};

}  // namespace concepttree::console
