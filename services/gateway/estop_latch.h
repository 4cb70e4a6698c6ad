// The e-stop latch: per robot and global. A latch holds until it is reset:
//   Latch("r1", why)   latches r1 (also before r1 ever connects);
//   Latch("", why)     latches every robot, also ones that connect later;
//   Reset("")          clears the global latch only: a robot latched for its own reason
//                      stays latched until its own reset;
//   Reset("r1")        clears r1's only, and is refused (CheckReset) while a global one holds.
// A robot's own reason wins over the global one.
//
// Durable form: ToJson / FromJson hold the latches and the last kMaxHistory latch and reset
// events (who, why, when); the gateway writes it with util::WriteFileDurably on every change
// and reads it at start (LoadOrLatchAll), so a killed and restarted gateway is still stopped.
// Not thread-safe: the gateway's mutex guards it (GatewayState).
#pragma once

#include <cstdint>
#include <deque>
#include <map>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"

namespace concepttree::services {

struct EStopEvent {
  int64_t unix_ms = 0;
  std::string action;    // "latch" or "reset"
  std::string robot_id;  // "" = global
  std::string operator_id;
  std::string reason;
};

class EStopLatch {
 public:
  static constexpr size_t kMaxHistory = 100;

  void Latch(const std::string& robot_id, const std::string& reason, int64_t unix_ms = 0);
  // FAILED_PRECONDITION for a per-robot reset while a global e-stop is latched.
  absl::Status CheckReset(const std::string& robot_id) const;
  // Clears as described above and records who and why; call CheckReset first.
  void Reset(const std::string& robot_id, const std::string& operator_id = "", const std::string& reason = "",
             int64_t unix_ms = 0);
  bool Latched(const std::string& robot_id) const;
  // The robot's reason, else the global one; "" when not latched.
  std::string Reason(const std::string& robot_id) const;
  bool global() const { return global_; }
  // What a (re)connecting latched robot is told.
  std::string StopMessage(const std::string& robot_id) const;
  const std::deque<EStopEvent>& history() const { return history_; }
  // Robots latched for their own reason (not through the global latch).
  std::vector<std::string> LatchedRobots() const;

  std::string ToJson() const;
  // INVALID_ARGUMENT (naming the problem) for text that is not a latch written by ToJson.
  static absl::StatusOr<EStopLatch> FromJson(const std::string& text);
  // The latch stored at `path`: none when the file does not exist; when it cannot be read or
  // parsed, a global latch whose reason says so (fail closed) and *warning set.
  static EStopLatch LoadOrLatchAll(const std::string& path, std::string* warning);

 private:
  void Record(EStopEvent event);

  bool global_ = false;
  std::string global_reason_;
  std::map<std::string, std::string> robots_;  // latched robot -> reason
  std::deque<EStopEvent> history_;
};

}  // namespace concepttree::services
