// The messages waiting to be written to one controller stream (gRPC allows one write in flight).
//
//   OutboundQueue q(256);
//   if (!q.Push(heartbeat, /*urgent=*/false)) { ... the controller is not reading ... }
//   q.Push(estop, /*urgent=*/true);      // never refused, and written before anything queued
//   while (auto m = q.Pop()) Write(*m);
//
// Bounded: past `capacity` a message is refused and the caller treats the controller as not
// reading (the gateway's heartbeat then cannot be queued and the ticker ends the session). An
// urgent message, the e-stop, is never refused and goes to the front.
// Thread-safety: none; the stream's reactor holds its lock around every call.
#pragma once

#include <cstddef>
#include <deque>
#include <optional>
#include <utility>

#include "concepttree/v1/gateway.pb.h"

namespace concepttree::services {

class OutboundQueue {
 public:
  explicit OutboundQueue(size_t capacity) : capacity_(capacity) {}

  // False, and nothing queued, when the queue is full and the message is not urgent.
  bool Push(v1::ControllerSessionResponse message, bool urgent) {
    if (!urgent && queue_.size() >= capacity_) {
      refused_ = true;
      return false;
    }
    if (urgent) {
      queue_.push_front(std::move(message));
    } else {
      queue_.push_back(std::move(message));
    }
    return true;
  }
  std::optional<v1::ControllerSessionResponse> Pop() {
    if (queue_.empty()) return std::nullopt;
    v1::ControllerSessionResponse m = std::move(queue_.front());
    queue_.pop_front();
    return m;
  }
  void Clear() { queue_.clear(); }
  size_t size() const { return queue_.size(); }
  bool empty() const { return queue_.empty(); }
  // Whether a message was ever refused.
  bool refused() const { return refused_; }

 private:
  size_t capacity_;
  std::deque<v1::ControllerSessionResponse> queue_;
  bool refused_ = false;
};

}  // namespace concepttree::services
