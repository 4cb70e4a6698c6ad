// The e-stop latch: per robot and global. A latch holds until it is reset:
//   Latch("r1", why)   latches r1 (also before r1 ever connects);
//   Latch("", why)     latches every robot, also ones that connect later;
//   Reset("")          clears the global latch and every robot's;
//   Reset("r1")        clears r1's only, and is refused (CheckReset) while a global one holds.
// A robot's own reason wins over the global one. Not thread-safe: the gateway's mutex
// guards it (GatewayState).
#pragma once

#include <map>
#include <string>

#include "absl/status/status.h"

namespace concepttree::services {

class EStopLatch {
 public:
  void Latch(const std::string& robot_id, const std::string& reason);
  // FAILED_PRECONDITION for a per-robot reset while a global e-stop is latched.
  absl::Status CheckReset(const std::string& robot_id) const;
  // Clears as described above; call CheckReset first.
  void Reset(const std::string& robot_id);
  bool Latched(const std::string& robot_id) const;
  // The robot's reason, else the global one; "" when not latched.
  std::string Reason(const std::string& robot_id) const;
  bool global() const { return global_; }
  // What a (re)connecting latched robot is told.
  std::string StopMessage(const std::string& robot_id) const;

 private:
  bool global_ = false;
  std::string global_reason_;
  std::map<std::string, std::string> robots_;  // latched robot -> reason
};

}  // namespace concepttree::services
