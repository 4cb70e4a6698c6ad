// The GatewayCore tests' controller side: a fake link that records what the gateway sends, a
// fake controller that answers on it as scripted, fast options, and the request of a test
// episode. Shared by gateway_core_test.cc (sessions, commands, modes) and
// gateway_safety_test.cc (e-stop, bounds, fail-closed); the peers are in gateway_fakes.h.
#pragma once

#include <atomic>
#include <chrono>
#include <cstdint>
#include <deque>
#include <map>
#include <memory>
#include <mutex>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include "gtest/gtest.h"
#include "services/gateway/gateway_core.h"
#include "tests/gateway/gateway_fakes.h"

namespace concepttree::services {
namespace gateway_test {

using testing::FakePeers;
using testing::WaitFor;
using testing::Clock;

class FakeLink : public ControllerLink {
 public:
  bool Send(const v1::ControllerSessionResponse& m, bool urgent) override {
    std::lock_guard<std::mutex> lock(mu_);
    if (closed_) return false;
    if (!urgent && inbox_.size() >= capacity_) return false;  // as the reactor's OutboundQueue
    if (urgent)
      inbox_.push_front(m);
    else
      inbox_.push_back(m);
    all_.push_back(m);
    return true;
  }
  // At most this many unread messages, as the real stream's queue bounds them.
  void SetCapacity(size_t n) {
    std::lock_guard<std::mutex> lock(mu_);
    capacity_ = n;
  }
  void Close(const absl::Status& s) override {
    std::lock_guard<std::mutex> lock(mu_);
    if (!closed_) close_status_ = s;
    closed_ = true;
  }
  std::optional<v1::ControllerSessionResponse> Pop() {
    std::lock_guard<std::mutex> lock(mu_);
    if (inbox_.empty()) return std::nullopt;
    auto m = inbox_.front();
    inbox_.pop_front();
    return m;
  }
  std::vector<v1::ControllerSessionResponse> All() {
    std::lock_guard<std::mutex> lock(mu_);
    return all_;
  }
  std::vector<v1::SkillCommand> Commands() {
    std::vector<v1::SkillCommand> out;
    for (const auto& m : All())
      if (m.has_command()) out.push_back(m.command());
    return out;
  }
  bool closed() {
    std::lock_guard<std::mutex> lock(mu_);
    return closed_;
  }
  absl::Status close_status() {
    std::lock_guard<std::mutex> lock(mu_);
    return close_status_;
  }

 private:
  std::mutex mu_;
  std::deque<v1::ControllerSessionResponse> inbox_;
  std::vector<v1::ControllerSessionResponse> all_;
  bool closed_ = false;
  absl::Status close_status_;
  size_t capacity_ = SIZE_MAX;
};

// Behaviour of the fake controller.
struct ControllerScript {
  int execute_ms = 5;                  // time per skill
  bool finish = true;                  // false: never reports a final state
  bool answer_cancel = true;           // CANCELED on a cancel
  bool heartbeat = true;
  std::string complete_after_skill;    // SUCCEEDED with task_complete after this skill
  std::set<std::string> abort_skills;  // ABORTED with a reason
  bool acknowledge_estop = true;       // EStopAcknowledged on an e-stop
};

class FakeController {
 public:
  FakeController(GatewayCore* core, std::string robot, std::vector<std::string> skills, ControllerScript script = {})
      : core_(core), link_(std::make_shared<FakeLink>()), script_(std::move(script)) {
    v1::RegisterController reg;
    reg.set_robot_id(robot);
    for (const auto& s : skills) reg.add_skills(s);
    reg.set_heartbeat_ms(20);
    auto s = core_->Register(reg, link_);
    EXPECT_TRUE(s.ok()) << s.status();
    if (s.ok()) session_ = *s;
    thread_ = std::thread([this] { Loop(); });
  }
  ~FakeController() {
    stop_ = true;
    thread_.join();
  }
  FakeLink* link() { return link_.get(); }
  const std::string& session() const { return session_; }
  void Silence() { silent_ = true; }
  // Goes on sending heartbeats but reads nothing more from the gateway.
  void StopReading() { deaf_ = true; }

 private:
  void Send(const v1::ControllerSessionRequest& m) {
    if (!silent_) (void)core_->OnMessage(session_, m);
  }
  void Update(const std::string& id, v1::CommandState st, const std::string& reason = "", bool complete = false) {
    v1::ControllerSessionRequest m;
    m.mutable_update()->set_command_id(id);
    m.mutable_update()->set_state(st);
    m.mutable_update()->set_reason(reason);
    m.mutable_update()->set_at_observation_pose(true);
    m.mutable_update()->set_task_complete(complete);
    Send(m);
  }
  void Loop() {
    auto next_beat = Clock::now();
    std::optional<v1::SkillCommand> running;
    Clock::time_point done_at;
    while (!stop_) {
      if (script_.heartbeat && Clock::now() >= next_beat) {
        v1::ControllerSessionRequest hb;
        hb.mutable_heartbeat()->set_at_observation_pose(!running);
        Send(hb);
        next_beat = Clock::now() + std::chrono::milliseconds(10);
      }
      while (!deaf_) {
        auto m = link_->Pop();
        if (!m) break;
        if (m->has_begin_episode()) {
          v1::ControllerSessionRequest r;
          r.mutable_ready()->set_episode_id(m->begin_episode().episode_id());
          r.mutable_ready()->set_ok(true);
          r.mutable_ready()->set_at_observation_pose(true);
          Send(r);
        } else if (m->has_command()) {
          Update(m->command().command_id(), v1::COMMAND_STATE_ACCEPTED);
          running = m->command();
          done_at = Clock::now() + std::chrono::milliseconds(script_.execute_ms);
        } else if (m->has_cancel() && running && m->cancel().command_id() == running->command_id()) {
          if (script_.answer_cancel) {
            Update(running->command_id(), v1::COMMAND_STATE_CANCELED, "canceled: " + m->cancel().reason());
            running.reset();
          }
        } else if (m->has_estop()) {
          if (running) Update(running->command_id(), v1::COMMAND_STATE_CANCELED, "e-stop");
          running.reset();
          if (script_.acknowledge_estop) {
            v1::ControllerSessionRequest ack;
            ack.mutable_estop_ack()->set_estop_id(m->estop().estop_id());
            Send(ack);
          }
        }
      }
      if (running && script_.finish && Clock::now() >= done_at) {
        const std::string skill = running->skill();
        if (script_.abort_skills.count(skill))
          Update(running->command_id(), v1::COMMAND_STATE_ABORTED, "precondition: " + skill);
        else
          Update(running->command_id(), v1::COMMAND_STATE_SUCCEEDED, "", skill == script_.complete_after_skill);
        running.reset();
      } else if (running) {
        v1::ControllerSessionRequest m;
        m.mutable_update()->set_command_id(running->command_id());
        m.mutable_update()->set_state(v1::COMMAND_STATE_EXECUTING);
        m.mutable_update()->set_progress(0.5);
        Send(m);
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(2));
    }
  }

  GatewayCore* core_;
  std::shared_ptr<FakeLink> link_;
  ControllerScript script_;
  std::string session_;
  std::atomic<bool> stop_{false};
  std::atomic<bool> silent_{false};
  std::atomic<bool> deaf_{false};
  std::thread thread_;
};

inline GatewayOptions FastOptions() {
  GatewayOptions o;
  o.heartbeat_ms = 20;
  o.lost_after_heartbeats = 5;
  // Not 100 ms: on a loaded host the fake controller's thread can stall that long, and
  // a lost session would end the episode under test. Lost detection itself is tested
  // (ASilentControllerIsMarkedLost waits 3 s; gateway_rooms_test uses an injected clock).
  o.min_lost_after_ms = 1000;
  o.observation_timeout_ms = 2000;
  o.frame_wait_ms = 500;
  o.stored_frame_wait_ms = 50;
  o.cancel_grace_ms = 200;
  return o;
}

// Where the runner of `episode_id` is; kEnded for an unknown episode.
inline RunnerPhase PhaseOf(const GatewayCore& core, const std::string& episode_id) {
  auto p = core.EpisodePhase(episode_id);
  return p.ok() ? *p : RunnerPhase::kEnded;
}

inline const std::vector<std::string> kSkills = {"open(box)", "move(ball, box)", "close(box)"};

inline v1::RunEpisodeRequest Request(v1::EpisodeMode mode, int max_steps = 0) {
  v1::RunEpisodeRequest r;
  r.set_task("t");
  r.set_robot_id("r1");
  r.set_mode(mode);
  r.set_max_steps(max_steps);
  r.set_command_timeout_ms(2000);
  return r;
}

}  // namespace gateway_test
}  // namespace concepttree::services
