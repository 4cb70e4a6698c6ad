#include "services/console/console_api.h"

#include <chrono>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/strip.h"
#include "google/protobuf/util/json_util.h"
#include "nlohmann/json.hpp"
#include "services/common/rpc.h"

namespace concepttree::console {
namespace {

using nlohmann::json;

int HttpStatusOf(grpc::StatusCode c) {
  switch (c) {
    case grpc::StatusCode::INVALID_ARGUMENT: return 400;
    case grpc::StatusCode::UNAUTHENTICATED: return 401;
    case grpc::StatusCode::PERMISSION_DENIED: return 403;
    case grpc::StatusCode::NOT_FOUND: return 404;
    case grpc::StatusCode::ALREADY_EXISTS:
    case grpc::StatusCode::FAILED_PRECONDITION:
    case grpc::StatusCode::ABORTED: return 409;
    case grpc::StatusCode::RESOURCE_EXHAUSTED: return 429;
    case grpc::StatusCode::UNAVAILABLE: return 503;
    case grpc::StatusCode::DEADLINE_EXCEEDED: return 504;
    default: return 500;
  }
}

const char* CodeName(grpc::StatusCode c) {
  switch (c) {
    case grpc::StatusCode::INVALID_ARGUMENT: return "INVALID_ARGUMENT";
    case grpc::StatusCode::UNAUTHENTICATED: return "UNAUTHENTICATED";
    case grpc::StatusCode::PERMISSION_DENIED: return "PERMISSION_DENIED";
    case grpc::StatusCode::NOT_FOUND: return "NOT_FOUND";
    case grpc::StatusCode::ALREADY_EXISTS: return "ALREADY_EXISTS";
    case grpc::StatusCode::FAILED_PRECONDITION: return "FAILED_PRECONDITION";
    case grpc::StatusCode::ABORTED: return "ABORTED";
    case grpc::StatusCode::RESOURCE_EXHAUSTED: return "RESOURCE_EXHAUSTED";
    case grpc::StatusCode::UNAVAILABLE: return "UNAVAILABLE";
    case grpc::StatusCode::DEADLINE_EXCEEDED: return "DEADLINE_EXCEEDED";
    default: return "INTERNAL";
  }
}

ConsoleReply Bad(const std::string& message) {
  return ErrorReply(grpc::Status(grpc::StatusCode::INVALID_ARGUMENT, message));
}

std::string ToJson(const google::protobuf::Message& m) {
  std::string out;
  google::protobuf::util::JsonPrintOptions o;
  o.always_print_primitive_fields = true;
  (void)google::protobuf::util::MessageToJsonString(m, &out, o);
  return out;
}

// One unary call: its response as JSON, or the error.
template <typename Stub, typename Req, typename Resp>
ConsoleReply Unary(Stub* stub, grpc::Status (Stub::*method)(grpc::ClientContext*, const Req&, Resp*), const Req& req,
                   int deadline_ms) {
  grpc::ClientContext ctx;
  services::SetDeadline(&ctx, deadline_ms);
  Resp resp;
  const grpc::Status s = (stub->*method)(&ctx, req, &resp);
  if (!s.ok()) return ErrorReply(s);
  return {200, ToJson(resp), "application/json"};
}

std::string Get(const Query& q, const std::string& key) {
  const auto it = q.find(key);
  return it == q.end() ? std::string() : it->second;
}

}  // namespace

ConsoleReply ErrorReply(const grpc::Status& status) {
  return {HttpStatusOf(status.error_code()),
          json({{"error", status.error_message()}, {"code", CodeName(status.error_code())}}).dump(),
          "application/json"};
}

ConsoleApi::ConsoleApi(std::shared_ptr<grpc::Channel> gateway, std::shared_ptr<grpc::Channel> store,
                       std::shared_ptr<grpc::Channel> policy, int deadline_ms)
    : gateway_(v1::GatewayService::NewStub(gateway)),
      store_(v1::StoreService::NewStub(store)),
      policy_(v1::PolicyService::NewStub(policy)),
      deadline_ms_(deadline_ms) {}

ConsoleReply ConsoleApi::Robots() {
  return Unary(gateway_.get(), &v1::GatewayService::Stub::ListRobots, v1::ListRobotsRequest(), deadline_ms_);
}

ConsoleReply ConsoleApi::Report(const std::string& episode_id) {
  v1::GetRunReportRequest r;
  r.set_episode_id(episode_id);
  ConsoleReply live = Unary(gateway_.get(), &v1::GatewayService::Stub::GetRunReport, r, deadline_ms_);
  if (live.http_status != 404) return live;
  v1::GetEpisodeReportRequest s;  // the gateway keeps recent episodes only
  s.set_episode_id(episode_id);
  return Unary(store_.get(), &v1::StoreService::Stub::GetEpisodeReport, s, deadline_ms_);
}

ConsoleReply ConsoleApi::Events(const std::string& episode_id, int64_t after_sequence, int wait_ms) {
  if (episode_id.empty()) return Bad("episode is required");
  grpc::ClientContext ctx;
  services::SetDeadline(&ctx, std::clamp(wait_ms, 50, 5000));
  v1::WatchEpisodeRequest r;
  r.set_episode_id(episode_id);
  r.set_after_sequence(std::max<int64_t>(after_sequence, 1));
  auto reader = gateway_->WatchEpisode(&ctx, r);
  json events = json::array();
  v1::WatchEpisodeResponse item;
  while (events.size() < 500 && reader->Read(&item)) events.push_back(json::parse(ToJson(item.event())));
  const grpc::Status s = reader->Finish();
  if (!s.ok() && s.error_code() != grpc::StatusCode::DEADLINE_EXCEEDED && s.error_code() != grpc::StatusCode::CANCELLED)
    return ErrorReply(s);
  return {200, json({{"events", events}}).dump(), "application/json"};
}

ConsoleReply ConsoleApi::Decision(const std::string& decision_id) {
  v1::ExplainRequest r;
  r.set_decision_id(decision_id);
  return Unary(policy_.get(), &v1::PolicyService::Stub::Explain, r, deadline_ms_);
}

ConsoleReply ConsoleApi::FramePng(int64_t frame_id) {
  grpc::ClientContext ctx;
  services::SetDeadline(&ctx, deadline_ms_);
  v1::GetFrameRequest r;
  r.set_frame_id(frame_id);
  v1::GetFrameResponse resp;
  const grpc::Status s = store_->GetFrame(&ctx, r, &resp);
  if (!s.ok()) return ErrorReply(s);
  const v1::Frame& f = resp.frame();
  if (f.encoding() != v1::IMAGE_ENCODING_PNG && f.encoding() != v1::IMAGE_ENCODING_JPEG)
    return ErrorReply(grpc::Status(grpc::StatusCode::FAILED_PRECONDITION,
                                   absl::StrCat("frame ", frame_id, " is stored as raw pixels, not PNG or JPEG")));
  return {200, f.image(), f.encoding() == v1::IMAGE_ENCODING_PNG ? "image/png" : "image/jpeg"};
}

ConsoleReply ConsoleApi::Tree(const std::string& task, const std::string& model_version) {
  if (task.empty() && model_version.empty()) return Bad("task or model is required");
  v1::ExportRequest r;
  r.set_task(task);
  r.set_model_version(model_version);
  r.set_format(v1::EXPORT_FORMAT_JSON);
  grpc::ClientContext ctx;
  services::SetDeadline(&ctx, deadline_ms_);
  v1::ExportResponse resp;
  const grpc::Status s = policy_->Export(&ctx, r, &resp);
  if (!s.ok()) return ErrorReply(s);
  json tree = json::parse(resp.text(), nullptr, false);
  if (tree.is_discarded()) return ErrorReply(grpc::Status(grpc::StatusCode::INTERNAL, "the tree export is not JSON"));
  return {200, json({{"modelVersion", resp.model_version()}, {"tree", tree}}).dump(), "application/json"};
}

// Long by design: one line per filter the audit view offers.
ConsoleReply ConsoleApi::Audit(const Query& q) {
  v1::AuditRequest r;
  r.set_episode_id(Get(q, "episode"));
  r.set_robot_id(Get(q, "robot"));
  r.set_model_version(Get(q, "model"));
  r.set_predicted_skill(Get(q, "skill"));
  r.set_expected_skill(Get(q, "expected"));
  r.set_concept_on_path(Get(q, "concept"));
  r.set_mismatch_only(Get(q, "mismatch") == "1");
  const std::string iv = Get(q, "intervened");
  if (iv == "yes") r.set_intervened(v1::INTERVENTION_FILTER_INTERVENED);
  else if (iv == "no") r.set_intervened(v1::INTERVENTION_FILTER_NOT_INTERVENED);
  else if (!iv.empty()) return Bad(absl::StrCat("intervened must be yes or no, got '", iv.substr(0, 40), "'"));
  int limit = 100;
  if (const std::string l = Get(q, "limit"); !l.empty() && (!absl::SimpleAtoi(l, &limit) || limit < 1 || limit > 1000))
    return Bad("limit must be an integer in [1, 1000]");
  r.set_limit(limit);
  grpc::ClientContext ctx;
  services::SetDeadline(&ctx, deadline_ms_);
  auto reader = store_->Audit(&ctx, r);
  json decisions = json::array();
  v1::AuditResponse page;
  while (reader->Read(&page))
    for (const v1::Decision& d : page.decisions()) decisions.push_back(json::parse(ToJson(d)));
  const grpc::Status s = reader->Finish();
  if (!s.ok()) return ErrorReply(s);
  return {200, json({{"decisions", decisions}}).dump(), "application/json"};
}

ConsoleReply ConsoleApi::Diagnose(const std::string& decision_id, const std::string& expected_skill) {
  v1::DiagnoseRequest r;
  r.set_decision_id(decision_id);
  r.set_expected_skill(expected_skill);
  return Unary(policy_.get(), &v1::PolicyService::Stub::Diagnose, r, deadline_ms_);
}

ConsoleReply ConsoleApi::Counterfactual(const std::string& decision_id, const std::string& skill) {
  v1::CounterfactualRequest r;
  r.set_decision_id(decision_id);
  r.set_skill(skill);
  return Unary(policy_.get(), &v1::PolicyService::Stub::Counterfactual, r, deadline_ms_);
}

ConsoleReply ConsoleApi::Intervene(const std::string& decision_id, const Query& edits, const std::string& operator_id) {
  v1::InterveneRequest r;
  r.set_decision_id(decision_id);
  r.set_operator_id(operator_id);
  for (const auto& [name, text] : edits) {
    double value = 0;
    if (!absl::SimpleAtod(text, &value)) return Bad(absl::StrCat("the value of '", name.substr(0, 60), "' is not a number"));
    v1::ConceptEdit* e = r.add_edits();
    absl::string_view concept_name = name;
    const bool history = absl::ConsumePrefix(&concept_name, "prev_");
    e->set_concept_name(std::string(concept_name));
    e->set_copy(history ? v1::CONCEPT_COPY_HISTORY : v1::CONCEPT_COPY_CURRENT);
    e->set_value(value);
  }
  return Unary(policy_.get(), &v1::PolicyService::Stub::Intervene, r, deadline_ms_);
}

ConsoleReply ConsoleApi::Approve(const std::string& episode_id, const std::string& decision_id,
                                 const std::string& operator_id) {
  v1::ApproveRequest r;
  r.set_episode_id(episode_id);
  r.set_decision_id(decision_id);
  r.set_operator_id(operator_id);
  return Unary(gateway_.get(), &v1::GatewayService::Stub::Approve, r, deadline_ms_);
}

ConsoleReply ConsoleApi::Override(const std::string& episode_id, const std::string& decision_id,
                                  const std::string& skill, const std::string& reason, const std::string& operator_id) {
  v1::OverrideRequest r;
  r.set_episode_id(episode_id);
  r.set_decision_id(decision_id);
  r.set_skill(skill);
  r.set_reason(reason);
  r.set_operator_id(operator_id);
  return Unary(gateway_.get(), &v1::GatewayService::Stub::Override, r, deadline_ms_);
}

ConsoleReply ConsoleApi::Control(const std::string& episode_id, const std::string& action,
                                 const std::string& operator_id) {
  if (action == "pause") {
    v1::PauseRequest r;
    r.set_episode_id(episode_id);
    return Unary(gateway_.get(), &v1::GatewayService::Stub::Pause, r, deadline_ms_);
  }
  if (action == "resume") {
    v1::ResumeRequest r;
    r.set_episode_id(episode_id);
    return Unary(gateway_.get(), &v1::GatewayService::Stub::Resume, r, deadline_ms_);
  }
  if (action == "step") {
    v1::StepRequest r;
    r.set_episode_id(episode_id);
    return Unary(gateway_.get(), &v1::GatewayService::Stub::Step, r, std::max(deadline_ms_, 120000));
  }
  if (action == "abort") {
    v1::AbortEpisodeRequest r;
    r.set_episode_id(episode_id);
    r.set_reason(absl::StrCat("aborted from the console by ", operator_id.empty() ? "an operator" : operator_id));
    return Unary(gateway_.get(), &v1::GatewayService::Stub::AbortEpisode, r, deadline_ms_);
  }
  return Bad(absl::StrCat("unknown action '", action.substr(0, 40), "' (pause, resume, step, abort)"));
}

ConsoleReply ConsoleApi::EStop(const std::string& robot_id, const std::string& reason, const std::string& operator_id) {
  v1::EStopRequest r;
  r.set_robot_id(robot_id);
  r.set_reason(absl::StrCat(reason.empty() ? "e-stop" : reason, " (console",
                            operator_id.empty() ? "" : ", " + operator_id, ")"));
  return Unary(gateway_.get(), &v1::GatewayService::Stub::EStop, r, deadline_ms_);
}

ConsoleReply ConsoleApi::ResetEStop(const std::string& robot_id, const std::string& reason,
                                    const std::string& operator_id) {
  v1::ResetEStopRequest r;
  r.set_robot_id(robot_id);
  r.set_operator_id(operator_id);
  r.set_reason(reason);
  return Unary(gateway_.get(), &v1::GatewayService::Stub::ResetEStop, r, deadline_ms_);
}

}  // namespace concepttree::console
