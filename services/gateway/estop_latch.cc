#include "services/gateway/estop_latch.h"

#include <filesystem>
#include <utility>

#include <nlohmann/json.hpp>

#include "absl/strings/str_cat.h"
#include "common/util/csv.h"

namespace concepttree::services {

void EStopLatch::Record(EStopEvent event) {
  history_.push_back(std::move(event));
  while (history_.size() > kMaxHistory) history_.pop_front();
}

void EStopLatch::Latch(const std::string& robot_id, const std::string& reason, int64_t unix_ms) {
  if (robot_id.empty()) {
    global_ = true;
    global_reason_ = reason;
  } else {
    robots_[robot_id] = reason;
  }
  Record({unix_ms, "latch", robot_id, "", reason});
}

absl::Status EStopLatch::CheckReset(const std::string& robot_id) const {
  if (!robot_id.empty() && global_)
    return absl::FailedPreconditionError(
        absl::StrCat("a global e-stop is latched (", global_reason_, "); reset it with an empty robot_id"));
  return absl::OkStatus();
}

void EStopLatch::Reset(const std::string& robot_id, const std::string& operator_id, const std::string& reason,
                       int64_t unix_ms) {
  if (robot_id.empty()) {
    global_ = false;
    global_reason_.clear();
  } else if (!global_) {
    robots_.erase(robot_id);
  } else {
    return;
  }
  Record({unix_ms, "reset", robot_id, operator_id, reason});
}

std::vector<std::string> EStopLatch::LatchedRobots() const {
  std::vector<std::string> out;
  for (const auto& [robot, reason] : robots_) out.push_back(robot);
  return out;
}

bool EStopLatch::Latched(const std::string& robot_id) const { return global_ || robots_.count(robot_id) > 0; }

std::string EStopLatch::Reason(const std::string& robot_id) const {
  auto it = robots_.find(robot_id);
  if (it != robots_.end()) return it->second;
  return global_ ? global_reason_ : "";
}

std::string EStopLatch::StopMessage(const std::string& robot_id) const {
  return absl::StrCat("e-stop latched at the gateway: ", Reason(robot_id));
}

std::string EStopLatch::ToJson() const {
  nlohmann::json j;
  j["format"] = "concepttree.estop.v1";
  j["global"] = global_;
  j["global_reason"] = global_reason_;
  j["robots"] = nlohmann::json::object();
  for (const auto& [robot, reason] : robots_) j["robots"][robot] = reason;
  j["history"] = nlohmann::json::array();
  for (const EStopEvent& e : history_)
    j["history"].push_back({{"unix_ms", e.unix_ms},
                            {"action", e.action},
                            {"robot_id", e.robot_id},
                            {"operator_id", e.operator_id},
                            {"reason", e.reason}});
  return j.dump(1, ' ', false, nlohmann::json::error_handler_t::replace) + "\n";
}

absl::StatusOr<EStopLatch> EStopLatch::FromJson(const std::string& text) {
  const nlohmann::json j = nlohmann::json::parse(text, nullptr, /*allow_exceptions=*/false);
  if (j.is_discarded() || !j.is_object()) return absl::InvalidArgumentError("the e-stop state is not a JSON object");
  if (j.value("format", "") != "concepttree.estop.v1")
    return absl::InvalidArgumentError("the e-stop state has no format \"concepttree.estop.v1\"");
  EStopLatch latch;
  try {
    latch.global_ = j.at("global").get<bool>();
    latch.global_reason_ = j.value("global_reason", "");
    for (const auto& [robot, reason] : j.at("robots").items()) latch.robots_[robot] = reason.get<std::string>();
    for (const auto& e : j.value("history", nlohmann::json::array()))
      latch.Record({e.value("unix_ms", int64_t{0}), e.value("action", ""), e.value("robot_id", ""),
                    e.value("operator_id", ""), e.value("reason", "")});
  } catch (const nlohmann::json::exception& e) {
    return absl::InvalidArgumentError(absl::StrCat("the e-stop state is malformed: ", e.what()));
  }
  return latch;
}

EStopLatch EStopLatch::LoadOrLatchAll(const std::string& path, std::string* warning) {
  std::error_code ec;
  if (!std::filesystem::exists(path, ec) && !ec) return EStopLatch();
  const absl::StatusOr<std::string> text = util::ReadFile(path);
  absl::StatusOr<EStopLatch> latch = text.ok() ? FromJson(*text) : text.status();
  if (latch.ok()) return *std::move(latch);
  *warning = absl::StrCat("e-stop state '", path, "' unreadable (", latch.status().message(),
                          "); every robot stays stopped until an operator resets");
  EStopLatch all;
  all.Latch("", *warning);
  return all;
}

}  // namespace concepttree::services
