// Labelling jobs (paper App. A.2 on a lab's own recordings): for a task's windows that have no
// answer yet, send each window's first frame to an OpenAI-compatible VLM (common/vlm), store
// the answer — or the reason there is none — with the labels of the window's frames in one
// store call (StoreService.PutLabelAnswer). Answers are reused across jobs by (image SHA-256,
// concept-set version, model, prompt version). A job is resumable by running it again: a
// window whose answer is stored is never asked again. No gRPC here: the store reaches the
// engine through LabelerBackend.
//
//   LabelerEngine engine(backend);
//   ASSIGN_OR_RETURN(v1::LabelingJob job, engine.Start(request));
//   engine.Watch(job.job_id(), [](const v1::LabelingJob& j) { ...; return true; }, [] { return false; });
//
// Bounds: `concurrency` requests in flight, `requests_per_second`, `max_requests` per job
// (each checked before every HTTP request, retries included); at most kMaxRunningJobs jobs at
// once and kMaxKeptJobs kept for Get / Watch. The API key lives in the running job only.
//
// Thread-safety: all methods are thread-safe.
#pragma once

#include <atomic>
#include <condition_variable>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "absl/status/statusor.h"
#include "concepttree/v1/labeler.pb.h"
#include "concepttree/v1/records.pb.h"
#include "concepttree/v1/store.pb.h"

namespace concepttree::services {

struct LabelerBackend {
  // The task's latest concept set (the engine requires it frozen).
  std::function<absl::StatusOr<v1::ConceptSet>(const std::string& task)> get_concept_set;
  // The task's episodes, or the one named (checked to belong to the task).
  std::function<absl::StatusOr<std::vector<v1::Episode>>(const std::string& task)> list_episodes;
  std::function<absl::StatusOr<v1::Episode>(const std::string& episode_id)> get_episode;
  // An episode's decision frames (window_index 0), with images.
  std::function<absl::StatusOr<std::vector<v1::Frame>>(const std::string& episode_id)> decision_frames;
  // Stored answers of an episode under an annotator.
  std::function<absl::StatusOr<std::vector<v1::LabelAnswer>>(const std::string& episode_id,
                                                             const std::string& annotator)>
      list_answers;
  // A valid stored answer with this cache key; nullopt when there is none.
  std::function<absl::StatusOr<std::optional<v1::LabelAnswer>>(const v1::FindLabelAnswerRequest&)> find_answer;
  // Stores an answer (and, when ok, the window's labels). ALREADY_EXISTS: the window has one.
  std::function<absl::StatusOr<v1::LabelAnswer>(const v1::LabelAnswer&)> put_answer;
};

class LabelerEngine {
 public:
  static constexpr int kMaxRunningJobs = 4;
  static constexpr size_t kMaxKeptJobs = 200;

  explicit LabelerEngine(LabelerBackend backend);
  ~LabelerEngine();

  // INVALID_ARGUMENT names a bad field; RESOURCE_EXHAUSTED when kMaxRunningJobs are running.
  absl::StatusOr<v1::LabelingJob> Start(const v1::StartLabelingRequest& req);
  absl::StatusOr<v1::LabelingJob> Get(const std::string& job_id);
  absl::StatusOr<v1::LabelingJob> Cancel(const std::string& job_id);
  // Calls on_update with every change until the job ends (or on_update returns false, or
  // is_cancelled says the watcher left).
  absl::Status Watch(const std::string& job_id, const std::function<bool(const v1::LabelingJob&)>& on_update,
                     const std::function<bool()>& is_cancelled);
  // Cancels every job and joins their threads.
  void Stop();

 private:
  struct Job;
  struct Window {
    std::string episode_id;
    v1::Frame frame;
  };
  void Run(Job* job);
  absl::StatusOr<std::vector<Window>> PendingWindows(Job* job, const v1::ConceptSet& set);
  void LabelWindows(Job* job, const v1::ConceptSet& set, std::vector<Window> windows);
  void Update(Job* job, const std::function<void(v1::LabelingJob&)>& change);

  LabelerBackend backend_;
  std::mutex mu_;
  std::condition_variable changed_;
  std::map<std::string, std::unique_ptr<Job>> jobs_;
  std::vector<std::string> order_;  // job ids, oldest first
  bool stopping_ = false;
};

// The request as it is kept and returned: defaults applied, the API key removed.
v1::StartLabelingRequest Normalized(const v1::StartLabelingRequest& req);
absl::Status ValidateStartLabeling(const v1::StartLabelingRequest& req);

}  // namespace concepttree::services
