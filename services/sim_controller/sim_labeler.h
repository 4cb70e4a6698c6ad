// The simulated VLM annotator of a recording cell (paper App. A.2 on the camera path).
//
// LabelingBackend wraps a SimCell as the RobotBackend of the controller. In record-mode
// episodes it asks the simulated VLM (common/sim/annotator.h) about the decision frame of
// every skill window — the concept ground truth of the scene before the skill, through the
// annotator's per-concept error rates and its "if uncertain, 0" bias — and, once the
// window's first frame is in the store (frames travel camera -> ingest -> store), gives that
// answer to the simulated VLM endpoint (sim_vlm_endpoint.h) under the stored image's hash. The
// labels themselves come the way a lab's do: the labeler service asks the endpoint over HTTP
// and stores the answer (`ctree label --endpoint <its URL> --model sim-vlm-v1 --annotator
// sim-vlm`). Other modes pass straight through.
//
//   LabelingBackend labeled(cell.get(), v1::StoreService::NewStub(MakeChannel(store)), vlm.get(), log);
//   ControllerClient client(options, &labeled);
//
// Labelling runs on its own thread, so a skill is never held up by it; a window whose
// frames do not all arrive (the ingest dropped some under back-pressure) is labelled with
// the frames that did, and the shortfall is logged. The destructor finishes the queued
// windows (bounded by LabelerOptions::settle_timeout_ms each).
//
// Thread-safety: as RobotBackend; the queue is internally locked.
#pragma once

#include <condition_variable>
#include <deque>
#include <functional>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>

#include "common/sim/annotator.h"
#include "concepttree/v1/store.grpc.pb.h"
#include "services/sim_controller/sim_cell.h"
#include "services/sim_controller/sim_vlm_endpoint.h"

namespace concepttree::simctl {

struct LabelerOptions {
  // How long to wait for a window's frames to reach the store; the wait also ends once
  // the count has not grown for `quiet_ms`.
  int settle_timeout_ms = 30000;
  int quiet_ms = 3000;
  int poll_ms = 100;
  int deadline_ms = 10000;  // per store call
};

class LabelingBackend final : public RobotBackend {
 public:
  LabelingBackend(SimCell* cell, std::unique_ptr<v1::StoreService::StubInterface> store, SimVlmEndpoint* vlm_endpoint,
                  std::function<void(const std::string&)> log, LabelerOptions options = {});
  ~LabelingBackend() override;

  std::vector<std::string> Skills() const override { return cell_->Skills(); }
  std::vector<std::string> Tasks() const override { return cell_->Tasks(); }
  std::string Description() const override { return cell_->Description() + ", simulated VLM labels"; }
  bool AtObservationPose() const override { return cell_->AtObservationPose(); }
  v1::EpisodeReady BeginEpisode(const v1::EpisodeBegin& begin) override;
  void EndEpisode(const v1::EpisodeEnd& end) override { cell_->EndEpisode(end); }
  SkillOutcome Execute(const v1::SkillCommand& command, const std::function<std::string()>& stop,
                       const std::function<void(double)>& progress) override;
  void EStop(const std::string& reason) override { cell_->EStop(reason); }
  bool Silent() const override { return cell_->Silent(); }

  // Windows whose answer is not yet with the endpoint (queued or being settled).
  int pending_windows() const;
  // Frames of the windows answered so far, and those windows (for logs and tests).
  int64_t labeled_frames() const;
  int64_t labeled_windows() const;
  // Blocks until the queue is empty (tests).
  void Drain();

 private:
  struct Job {
    std::string episode_id;
    int step = 0;
    std::vector<uint8_t> labels;  // task concept order
  };
  void Worker();
  void LabelWindow(const Job& job);

  SimCell* const cell_;
  const std::unique_ptr<v1::StoreService::StubInterface> store_;
  SimVlmEndpoint* const vlm_endpoint_;
  const std::function<void(const std::string&)> log_;
  const LabelerOptions options_;

  mutable std::mutex mu_;
  std::condition_variable cv_;
  std::deque<Job> jobs_;
  bool busy_ = false;
  bool stopping_ = false;
  std::string recording_episode_;                 // empty: not a record-mode episode
  std::optional<sim::SimulatedVlmAnnotator> vlm_;  // of the recording episode
  int64_t labeled_frames_ = 0;
  int64_t labeled_windows_ = 0;
  std::thread worker_;
};

}  // namespace concepttree::simctl
