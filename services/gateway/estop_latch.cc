#include "services/gateway/estop_latch.h"

#include "absl/strings/str_cat.h"

namespace concepttree::services {

void EStopLatch::Latch(const std::string& robot_id, const std::string& reason) {
  if (robot_id.empty()) {
    global_ = true;
    global_reason_ = reason;
  } else {
    robots_[robot_id] = reason;
  }
}

absl::Status EStopLatch::CheckReset(const std::string& robot_id) const {
  if (!robot_id.empty() && global_)
    return absl::FailedPreconditionError(
        absl::StrCat("a global e-stop is latched (", global_reason_, "); reset it with an empty robot_id"));
  return absl::OkStatus();
}

void EStopLatch::Reset(const std::string& robot_id) {
  if (robot_id.empty()) {
    global_ = false;
    global_reason_.clear();
    robots_.clear();
  } else if (!global_) {
    robots_.erase(robot_id);
  }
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

}  // namespace concepttree::services
