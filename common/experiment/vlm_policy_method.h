// The VLM-policy baseline in the experiment (paper Table 1's first row): at every test decision
// the VLM is shown the decision frame (with history, the previous step's decision frame first),
// the task and its skill library, and names the next skill (vlm/skill_policy.h). The paper's
// protocol as for the other methods: the expert skill runs whatever was named; a step whose
// answer stays invalid or unreachable counts as wrong. A VLM has no training seed: it is asked
// once per decision and its CR is one value, not a mean over seeds.
//
//   VlmPolicyOptions v{.endpoint = "http://127.0.0.1:8000/v1", .model = "Qwen2-VL"};
//   ASSIGN_OR_RETURN(std::vector<VlmPolicyRun> r, EvaluateVlmPolicy(data, v));  // w/o and w/ history
//
// Thread-safety: reentrant; asks on v.concurrency threads.
#pragma once

#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "common/experiment/data.h"

namespace concepttree::experiment {

inline constexpr char kVlmPolicy[] = "VLM Policy";

struct VlmPolicyOptions {
  std::string endpoint;  // OpenAI-compatible base URL; empty: the method is not run
  std::string model;
  std::string api_key{};
  int concurrency = 4;
  int max_requests_per_step = 6;
};

struct VlmPolicyRun {
  std::string task{};
  bool history = false;
  double cr = 0, step_accuracy = 0;  // over the test episodes
  int decisions = 0, unanswered = 0;  // unanswered: no valid skill after the retries
  int requests = 0;
  int64_t prompt_tokens = 0, completion_tokens = 0;
  std::string model{};         // as the server named it
  std::string first_failure{};  // the first unanswered decision's reason
};

// Needs data.test_images (DataOptions::keep_test_images). Two runs: without and with history.
// FAILED_PRECONDITION when no decision at all got an answer (a dead endpoint, a refused key):
// a baseline of zeros would say the VLM chose wrong when it was never asked.
absl::StatusOr<std::vector<VlmPolicyRun>> EvaluateVlmPolicy(const TaskData& data, const VlmPolicyOptions& options);

}  // namespace concepttree::experiment
