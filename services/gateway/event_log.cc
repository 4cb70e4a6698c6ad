#include "services/gateway/event_log.h"

#include <algorithm>

#include "services/common/timestamp.h"

namespace concepttree::services {

v1::EpisodeEvent EventLog::Make(const std::string& episode_id, const std::string& robot_id, v1::EpisodeEventKind kind,
                                int step, const std::string& detail) {
  v1::EpisodeEvent ev;
  ev.set_episode_id(episode_id);
  ev.set_robot_id(robot_id);
  ev.set_kind(kind);
  ev.set_step(step);
  ev.set_detail(detail);
  return ev;
}

int64_t EventLog::Emit(v1::EpisodeEvent ev) {
  const int64_t seq = next_++;
  ev.set_event_sequence(seq);
  *ev.mutable_time() = NowTimestamp();
  events_.push_back(std::move(ev));
  while (events_.size() > max_events_) events_.pop_front();
  return seq;
}

std::vector<v1::EpisodeEvent> EventLog::After(int64_t* cursor, const std::string& episode_id) const {
  std::vector<v1::EpisodeEvent> batch;
  if (events_.empty()) return batch;
  const int64_t first = events_.front().event_sequence();
  for (size_t i = static_cast<size_t>(std::max<int64_t>(0, *cursor + 1 - first)); i < events_.size(); ++i) {
    const auto& ev = events_[i];
    if (episode_id.empty() || ev.episode_id() == episode_id) batch.push_back(ev);
  }
  *cursor = std::max(*cursor, events_.back().event_sequence());
  return batch;
}

}  // namespace concepttree::services
