#include "common/experiment/vlm_policy_method.h"

#include <atomic>
#include <mutex>
#include <thread>

#include "absl/strings/str_cat.h"
#include "common/image/image.h"
#include "common/metrics/episode_metrics.h"
#include "common/util/status_macros.h"
#include "common/vlm/skill_policy.h"

namespace concepttree::experiment {
namespace {

// One decision: which test step, and the frame(s) it is shown.
struct Ask {
  size_t episode = 0, step = 0;
  int row = 0, previous_row = -1;
};

int SkillIndex(const std::vector<std::string>& skills, const std::string& s) {
  for (size_t i = 0; i < skills.size(); ++i)
    if (skills[i] == s) return static_cast<int>(i);
  return -1;
}

absl::StatusOr<VlmPolicyRun> RunOnce(const TaskData& data, const std::vector<std::string>& pngs, bool history,
                                     const VlmPolicyOptions& o) {
  const std::vector<std::string>& skills = data.task->skills;
  vlm::ChatClient client({.base_url = o.endpoint, .api_key = o.api_key});
  vlm::RetryPolicy retry;
  retry.max_requests = o.max_requests_per_step;
  vlm::VlmSkillPolicy policy(&client, o.model, {.task = data.task->name, .skills = skills}, retry, {});
  std::vector<Ask> asks;
  std::vector<metrics::EpisodeResult> results(data.test.size());
  for (size_t e = 0; e < data.test.size(); ++e) {
    const TestEpisode& ep = data.test[e];
    results[e].predicted.assign(ep.steps.size(), -1);
    for (size_t k = 0; k < ep.steps.size(); ++k) {
      results[e].expected.push_back(SkillIndex(skills, ep.steps[k].expected));
      asks.push_back({e, k, ep.steps[k].row, history && k > 0 ? ep.steps[k - 1].row : -1});
    }
  }
  VlmPolicyRun run;
  run.task = data.task->id;
  run.history = history;
  run.model = o.model;
  std::mutex mu;
  std::atomic<size_t> next{0};
  auto work = [&] {
    for (size_t i = next++; i < asks.size(); i = next++) {
      const Ask& a = asks[i];
      vlm::SkillChoice c = policy.Choose(pngs[static_cast<size_t>(a.row)],
                                         a.previous_row >= 0 ? pngs[static_cast<size_t>(a.previous_row)] : "");
      std::lock_guard<std::mutex> l(mu);
      run.requests += c.asked.requests;
      run.prompt_tokens += c.asked.prompt_tokens;
      run.completion_tokens += c.asked.completion_tokens;
      if (c.asked.status.ok()) {
        results[a.episode].predicted[a.step] = SkillIndex(skills, c.skill);
        run.model = c.asked.model;
      } else {
        ++run.unanswered;
        if (run.first_failure.empty()) run.first_failure = std::string(c.asked.status.message());
      }
    }
  };
  std::vector<std::thread> pool;
  const int n = std::max(1, std::min<int>(o.concurrency, static_cast<int>(asks.size())));
  for (int t = 1; t < n; ++t) pool.emplace_back(work);
  work();
  for (auto& t : pool) t.join();
  run.decisions = static_cast<int>(asks.size());
  if (run.unanswered == run.decisions)
    return absl::FailedPreconditionError(absl::StrCat("the VLM policy at ", o.endpoint, " answered none of ",
                                                      run.decisions, " decisions: ", run.first_failure));
  ASSIGN_OR_RETURN(run.cr, metrics::MeanCompletionRate(results));
  ASSIGN_OR_RETURN(run.step_accuracy, metrics::PooledStepAccuracy(results));
  return run;
}

}  // namespace

absl::StatusOr<std::vector<VlmPolicyRun>> EvaluateVlmPolicy(const TaskData& data, const VlmPolicyOptions& options) {
  if (data.test_images.size() != static_cast<size_t>(data.num_test_steps()))
    return absl::FailedPreconditionError("the VLM policy needs the test decision frames (DataOptions::keep_test_images)");
  RETURN_IF_ERROR(vlm::ValidateBaseUrl(options.endpoint));
  if (options.model.empty()) return absl::InvalidArgumentError("the VLM policy needs a model name");
  std::vector<std::string> pngs;
  for (const cv::Mat& m : data.test_images) {
    ASSIGN_OR_RETURN(std::string png, image::EncodeImage(m));
    pngs.push_back(std::move(png));
  }
  std::vector<VlmPolicyRun> runs;
  for (bool history : {false, true}) {
    ASSIGN_OR_RETURN(VlmPolicyRun r, RunOnce(data, pngs, history, options));
    runs.push_back(std::move(r));
  }
  return runs;
}

}  // namespace concepttree::experiment
