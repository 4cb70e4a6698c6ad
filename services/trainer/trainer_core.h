// Training jobs: load episodes, frames and labels from the store, encode frames once per
// encoder version (feature cache in the store), train the concept layer and the tree,
// validate on held-out episodes, register the model. One job runs at a time; others wait.
// No gRPC: the store and the model switch reach it through TrainerBackend.
//
//   TrainerEngine engine(backend);
//   ASSIGN_OR_RETURN(v1::TrainingJob job, engine.Start(request));
//   engine.Watch(job.job_id(), [](const v1::TrainingJob& j) { ...; return true; });
//
// Thread-safety: all methods are thread-safe.
#pragma once

#include <atomic>
#include <condition_variable>
#include <deque>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "absl/status/statusor.h"
#include "common/encoder/encoder.h"
#include "common/pipeline/training_data.h"
#include "concepttree/v1/store.pb.h"
#include "concepttree/v1/trainer.pb.h"

namespace concepttree::services {

struct TrainerBackend {
  std::function<absl::StatusOr<std::vector<v1::Episode>>(const std::string& task, const std::string& split)>
      list_episodes;
  std::function<absl::StatusOr<v1::Episode>(const std::string& id)> get_episode;
  std::function<absl::StatusOr<std::vector<v1::Frame>>(const std::string& episode_id)> list_frames;  // with images
  std::function<absl::StatusOr<std::vector<v1::Label>>(const std::string& episode_id, const std::string& annotator)>
      list_labels;
  std::function<absl::StatusOr<v1::ConceptSet>(const std::string& task)> get_concept_set;
  // The task's skill library (its training_defaults); NOT_FOUND when the task has none.
  std::function<absl::StatusOr<v1::SkillLibrary>(const std::string& task)> get_skill_library;
  std::function<absl::StatusOr<v1::GetFeaturesResponse>(const v1::GetFeaturesRequest&)> get_features;
  std::function<absl::Status(const v1::PutFeaturesRequest&)> put_features;
  std::function<absl::StatusOr<v1::ModelInfo>(const v1::PutModelRequest&)> put_model;
  // store.ActivateModel, then tell the concept and policy services to reload.
  std::function<absl::StatusOr<v1::ModelInfo>(const std::string& version)> activate;
};

class TrainerEngine {
 public:
  // Bounded memory: jobs waiting to run (Start beyond it is RESOURCE_EXHAUSTED), and jobs kept
  // for Get / Watch (the oldest ended ones are forgotten first).
  static constexpr size_t kMaxQueuedJobs = 16;
  static constexpr size_t kMaxKeptJobs = 200;

  explicit TrainerEngine(TrainerBackend backend);
  ~TrainerEngine();

  absl::StatusOr<v1::TrainingJob> Start(const v1::StartTrainingRequest& req);
  absl::StatusOr<v1::TrainingJob> Get(const std::string& job_id);
  absl::StatusOr<v1::TrainingJob> Cancel(const std::string& job_id);
  // Calls on_update with every change until the job ends (or on_update returns false,
  // or `is_cancelled` says the watcher left).
  absl::Status Watch(const std::string& job_id, const std::function<bool(const v1::TrainingJob&)>& on_update,
                     const std::function<bool()>& is_cancelled);
  absl::StatusOr<v1::ModelInfo> Activate(const std::string& version) { return backend_.activate(version); }
  void Stop();

 private:
  struct Job {
    v1::TrainingJob state;
    std::atomic<bool> cancel{false};
    int64_t version = 0;  // bumps on every update
    double stage_start = 0;
  };
  struct LoadedEpisode;
  void Worker();
  // One job from its request to a registered model: load, encode (with the store's feature
  // cache), assemble, train, score the validation episodes, register.
  absl::Status Run(Job* job);
  void StartStage(Job* job, v1::TrainingStage stage, int64_t total);
  // The request's episodes, or the task's training split.
  absl::StatusOr<std::vector<v1::Episode>> EpisodesToTrainOn(const v1::StartTrainingRequest& req) const;
  absl::StatusOr<std::vector<LoadedEpisode>> LoadEpisodes(Job* job, const v1::StartTrainingRequest& req,
                                                          const std::vector<std::string>& names,
                                                          pipeline::FrameLabels* labels);
  absl::StatusOr<pipeline::FrameFeatures> EncodeFrames(Job* job, const encoder::Encoder& enc,
                                                       const std::vector<LoadedEpisode>& loaded);
  absl::Status Register(Job* job, const v1::StartTrainingRequest& req, const v1::ModelFile& mf,
                        const std::map<std::string, double>& metrics);
  // The request with an unset skill_loss_weight / max_depth taken from the task's skill
  // library (training_defaults), else 0.1 / 7.
  absl::StatusOr<v1::StartTrainingRequest> ResolveTaskDefaults(v1::StartTrainingRequest req) const;
  void Update(Job* job, const std::function<void(v1::TrainingJob*)>& fn);
  // Drops the oldest ended jobs while kMaxKeptJobs are kept. mu_ held.
  void ForgetEndedJobsLocked();

  TrainerBackend backend_;
  std::mutex mu_;
  std::condition_variable cv_;
  std::map<std::string, std::shared_ptr<Job>> jobs_;
  std::deque<std::string> job_order_;  // ids in the order they were started
  std::deque<std::shared_ptr<Job>> queue_;
  bool stop_ = false;
  std::thread worker_;
};

}  // namespace concepttree::services
