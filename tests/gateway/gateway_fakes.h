// Fakes of the gateway's peers for tests: store, ingest and policy as programmable
// functions over a three-skill task "t" (open(box), move(ball, box), close(box)).
// Thread-safety: FakePeers' functions may be called from any thread.
#pragma once

#include <atomic>
#include <chrono>
#include <functional>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "services/gateway/gateway_core.h"

namespace concepttree::services::testing {

using Clock = std::chrono::steady_clock;

inline void SetNowTs(google::protobuf::Timestamp* ts, int offset_ms = 0) {
  const auto ns = std::chrono::duration_cast<std::chrono::nanoseconds>(
                      (std::chrono::system_clock::now() + std::chrono::milliseconds(offset_ms)).time_since_epoch())
                      .count();
  ts->set_seconds(ns / 1000000000);
  ts->set_nanos(static_cast<int32_t>(ns % 1000000000));
}

template <typename Pred>
inline bool WaitFor(Pred pred, int ms = 5000) {
  const auto until = Clock::now() + std::chrono::milliseconds(ms);
  while (Clock::now() < until) {
    if (pred()) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  return pred();
}

// Store, ingest and policy as programmable fakes.
struct FakePeers {
  std::mutex mu;
  v1::SkillLibrary library;
  std::vector<v1::Episode> episodes;
  std::vector<v1::Override> overrides;
  std::vector<v1::CommandResult> stored_commands;  // what put_command received, in order
  std::vector<v1::EpisodeReport> stored_reports;   // what put_report received
  std::vector<v1::PredictRequest> predictions;
  std::function<std::string(int step)> predict_skill;  // the policy's answer per step
  std::function<void(int step, v1::Decision*)> decorate;  // e.g. the decision's margin and confidence
  int frame_age_ms = 0;                                // how old the latest frame is
  std::atomic<bool> store_down{false};                 // put_command answers UNAVAILABLE
  std::atomic<int> unstored_polls{0};                  // polls that see the frame not stored yet
  int dry_runs = 0;                                    // warm-up predictions
  std::atomic<int64_t> sequence{0};

  size_t Predictions() {
    std::lock_guard<std::mutex> lock(mu);
    return predictions.size();
  }

  FakePeers() {
    library.set_task("t");
    for (const char* s : {"open(box)", "move(ball, box)", "close(box)"}) {
      auto* k = library.add_skills();
      k->set_name(s);
    }
    for (const char* s : {"open(box)", "move(ball, box)", "close(box)"}) library.add_expert_sequence(s);
    predict_skill = [this](int step) { return library.expert_sequence(step % library.expert_sequence_size()); };
  }

  GatewayPeers Make() {
    GatewayPeers p;
    p.get_skill_library = [this](const std::string& task) -> absl::StatusOr<v1::SkillLibrary> {
      if (task != "t") return absl::NotFoundError("store.GetSkillLibrary: no skill library for task " + task);
      return library;
    };
    p.create_episode = [this](const v1::Episode& e) -> absl::StatusOr<v1::Episode> {
      std::lock_guard<std::mutex> lock(mu);
      episodes.push_back(e);
      return e;
    };
    p.latest_frame = [this](const v1::GetLatestFrameRequest& q) -> absl::StatusOr<v1::GetLatestFrameResponse> {
      v1::GetLatestFrameResponse r;
      r.set_will_be_stored(true);  // an ingest that stores every frame
      v1::Frame& f = *r.mutable_frame();
      f.set_robot_id(q.robot_id());
      // A camera at ~1 kHz: every poll sees a newer frame.
      const int64_t seq = ++sequence;
      f.set_sequence(std::max(seq, q.min_sequence()));
      sequence = f.sequence();
      f.set_frame_id(unstored_polls-- > 0 ? 0 : 1000 + f.sequence());
      f.set_image("png");
      f.set_encoding(v1::IMAGE_ENCODING_PNG);
      SetNowTs(f.mutable_receive_time(), -frame_age_ms);
      return r;
    };
    p.predict = [this](const v1::PredictRequest& q) -> absl::StatusOr<v1::PredictResponse> {
      std::lock_guard<std::mutex> lock(mu);
      v1::PredictResponse r;
      v1::Decision& d = *r.mutable_decision();
      if (q.dry_run()) {  // the gateway's warm-up: nothing recorded
        ++dry_runs;
        d.set_skill(predict_skill(0));
        return r;
      }
      predictions.push_back(q);
      d.set_decision_id("d-" + std::to_string(predictions.size()));
      d.set_model_version("t-1");
      d.set_skill(predict_skill(q.step()));
      d.set_frame_id(q.frame().frame_id());
      r.mutable_timings()->set_tree_ms(0.25);
      if (decorate) decorate(q.step(), &d);
      return r;
    };
    p.put_override = [this](const v1::Override& o) -> absl::StatusOr<v1::Override> {
      std::lock_guard<std::mutex> lock(mu);
      v1::Override out = o;
      out.set_override_id("o-" + std::to_string(overrides.size() + 1));
      overrides.push_back(out);
      return out;
    };
    p.put_command = [this](const v1::CommandResult& c) -> absl::StatusOr<v1::CommandResult> {
      if (store_down) return absl::UnavailableError("store unreachable");
      std::lock_guard<std::mutex> lock(mu);
      stored_commands.push_back(c);
      return c;
    };
    p.put_report = [this](const v1::EpisodeReport& r) -> absl::StatusOr<v1::EpisodeReport> {
      std::lock_guard<std::mutex> lock(mu);
      stored_reports.push_back(r);
      return r;
    };
    return p;
  }
};

}  // namespace concepttree::services::testing
