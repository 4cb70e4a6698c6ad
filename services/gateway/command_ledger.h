// The command table: UUID command ids, states ACCEPTED -> EXECUTING -> SUCCEEDED / ABORTED /
// CANCELED (REJECTED at the gateway), deadlines, and the results kept for GetResult. A final
// state never changes: Finalize and Apply leave an ended command as it is. Old final results
// are evicted beyond max_results (never one still in flight).
// Not thread-safe: the gateway's mutex guards it (GatewayState); waiting for a result is
// GatewayState::WaitLocked on the ledger's state.
#pragma once

#include <chrono>
#include <deque>
#include <map>
#include <memory>
#include <string>

#include "absl/status/statusor.h"
#include "services/gateway/gateway_options.h"

namespace concepttree::services {

struct CommandRecord {
  v1::CommandResult result;
  GatewayClock::time_point deadline;
  bool cancel_sent = false;
  // When the command was written to the controller's stream, and how long its first answer
  // took (DecisionTimings.command_ms); measured on the steady clock, not GatewayClock.
  std::chrono::steady_clock::time_point sent_at{};
  double answered_ms = 0;

  bool final() const { return IsFinalState(result.state()); }
};

class CommandLedger {
 public:
  explicit CommandLedger(size_t max_results) : max_results_(max_results) {}

  // A new command (not yet in the ledger): a fresh UUID, `sent` now, state unspecified.
  static std::shared_ptr<CommandRecord> Draft(const std::string& robot_id, const std::string& skill,
                                              const std::string& decision_id, const std::string& episode_id,
                                              int step);
  // Keeps `c` (evicting the oldest final results beyond max_results) and returns it.
  std::shared_ptr<CommandRecord> Insert(std::shared_ptr<CommandRecord> c);
  std::shared_ptr<CommandRecord> Find(const std::string& command_id) const;
  // NOT_FOUND for an unknown (or evicted) id.
  absl::StatusOr<v1::CommandResult> Get(const std::string& command_id) const;
  // Sets a final state with its reason and end time; false (and nothing changes) when the
  // command already ended.
  static bool Finalize(CommandRecord* c, v1::CommandState state, const std::string& reason);

  enum class Update { kIgnored, kProgress, kFinal };
  // A controller's CommandUpdate. kIgnored for an ended command; kFinal when the update
  // reports a final state: its fields are copied, and the caller then calls Finalize (with
  // its side effects). INVALID_ARGUMENT for a state a controller may not report.
  static absl::StatusOr<Update> Apply(CommandRecord* c, const v1::CommandUpdate& u);

  size_t size() const { return commands_.size(); }
  size_t max_results() const { return max_results_; }

 private:
  const size_t max_results_;
  std::map<std::string, std::shared_ptr<CommandRecord>> commands_;  // by command id
  std::deque<std::string> order_;                                   // for eviction of old results
};

}  // namespace concepttree::services
