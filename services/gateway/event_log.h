// The episode events: numbered (event_sequence, from 1), time-stamped, bounded (the oldest
// are dropped beyond max_events). Watchers read with a cursor (the last sequence they saw)
// and wait on the gateway's condition variable, which Emit's caller notifies.
// Not thread-safe: the gateway's mutex guards it (GatewayState).
#pragma once

#include <deque>
#include <string>
#include <vector>

#include "concepttree/v1/gateway.pb.h"

namespace concepttree::services {

class EventLog {
 public:
  explicit EventLog(size_t max_events) : max_events_(max_events) {}

  static v1::EpisodeEvent Make(const std::string& episode_id, const std::string& robot_id, v1::EpisodeEventKind kind,
                               int step, const std::string& detail);
  // Numbers and time-stamps `event`, keeps it; returns its sequence.
  int64_t Emit(v1::EpisodeEvent event);
  // The sequence of the newest event (0 before the first).
  int64_t last_sequence() const { return next_ - 1; }
  // Events after *cursor that are still kept (of `episode_id`, or all when empty); moves
  // *cursor past every kept event.
  std::vector<v1::EpisodeEvent> After(int64_t* cursor, const std::string& episode_id) const;

 private:
  const size_t max_events_;
  std::deque<v1::EpisodeEvent> events_;
  int64_t next_ = 1;
};

}  // namespace concepttree::services
