#include "common/experiment/experiment.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <thread>
#include <atomic>
#include <utility>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "common/encoder/encoder.h"
#include "common/experiment/progress.h"
#include "common/experiment/seed_results.h"
#include "common/experiment/seed_study.h"
#include "common/pipeline/concept_tree.h"
#include "common/sim/task.h"
#include "common/util/status_macros.h"

namespace concepttree::experiment {
namespace {

using internal::FileSeed;
using internal::FileSeedAccuracy;
using internal::SeedUnits;

using Clock = std::chrono::steady_clock;
double Since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }

// What the report says about a task's data.
TaskInfo TaskInfoFor(const sim::TaskSpec& spec, const TaskData& data, const ConditionedInputs& inputs,
                     const ExperimentOptions& o) {
  const std::string& task = spec.id;
  const int m = spec.num_concepts();
  const sim::TaskSpec* spec_ptr = &spec;
  TaskInfo info;
  info.id = task;
  info.name = spec_ptr->name;
  info.num_concepts = m;
  info.num_skills = static_cast<int>(data.classes.size());
  info.num_steps = spec_ptr->num_steps();
  info.lambda = spec_ptr->skill_loss_weight;
  info.train_episodes = static_cast<int>(data.train.size());
  info.train_frames = data.num_train_frames();
  info.frames_per_window = data.frames_per_window;
  info.test_episodes = static_cast<int>(data.test.size());
  info.test_steps = data.num_test_steps();
  info.data_seconds = data.wall_seconds;
  info.render_seconds = data.render_seconds;
  info.encode_seconds = data.encode_seconds;
  info.window_drift = data.window_drift;
  info.feature_cache_hits = data.cache_hits;
  info.feature_cache_misses = data.cache_misses;
  info.label_error = data.label_error;
  info.concept_input_dim = o.condition_inputs ? inputs.transform.output_dim() : data.feature_dim;
  info.concepts = spec_ptr->concepts;
  info.classes = data.classes;
  return info;
}

// The concept-accuracy entry of a task before any seed: the true share of each concept.
ConceptAccuracyResult EmptyAccuracy(const std::string& task, const TaskData& data, int m) {
  ConceptAccuracyResult acc;
  acc.task = task;
  acc.test_accuracy.assign(m, {});
  acc.train_label_accuracy.assign(m, {});
  acc.test_brier.assign(m, {});
  acc.path_uses.assign(m, 0);
  acc.path_wrong.assign(m, 0);
  acc.test_true_fraction.assign(m, 0.0);
  for (const TestEpisode& ep : data.test)
    for (const TestStep& st : ep.steps)
      for (int k = 0; k < m; ++k) acc.test_true_fraction[k] += st.truth[k];
  for (int k = 0; k < m; ++k) acc.test_true_fraction[k] /= std::max(1, data.num_test_steps());
  return acc;
}

// Every seed of one task on o.seed_threads workers, each into its own part of the results;
// the parts are filed in seed order (the same results as one thread).
absl::Status RunSeeds(const ExperimentOptions& o, const TaskData& data, const ConditionedInputs& inputs,
                      ProgressBar* bar, ExperimentResults* res, ConceptAccuracyResult* acc) {
  std::vector<ExperimentResults> parts(o.seeds);
  std::vector<ConceptAccuracyResult> acc_parts(o.seeds, *acc);
  std::vector<absl::Status> seed_status(o.seeds);
  std::atomic<int> next{0};
  auto worker = [&] {
    for (int s = next++; s < o.seeds; s = next++)
      seed_status[s] = internal::SeedStudy(o, data, &inputs, s, bar, &parts[s], &acc_parts[s]).Run();
  };
  const int hw = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  const int workers = std::clamp(o.seed_threads > 0 ? o.seed_threads : hw, 1, o.seeds);
  std::vector<std::thread> pool;
  for (int w = 1; w < workers; ++w) pool.emplace_back(worker);
  worker();
  for (auto& t : pool) t.join();
  for (int s = 0; s < o.seeds; ++s) {
    RETURN_IF_ERROR(seed_status[s]);
    FileSeed(parts[s], s, res);
    FileSeedAccuracy(acc_parts[s], s, acc);
  }
  return absl::OkStatus();
}

}  // namespace

const std::vector<std::string>& MethodNames() {
  static const std::vector<std::string> m = {kLabelFreeCbm, kVlgCbm, kConceptSlc, kConceptTree};
  return m;
}

ExperimentOptions ExperimentOptions::Full(std::vector<std::string> tasks) {
  ExperimentOptions o;
  o.tasks = std::move(tasks);
  return o;
}

ExperimentOptions ExperimentOptions::Quick(const std::string& task) {
  ExperimentOptions o;
  o.tasks = {task};
  o.seeds = 2;
  o.quick = true;
  o.preset = "quick";
  o.data.frame_stride = 5;
  o.linear_path_points = 50;
  return o;
}

ExperimentOptions ExperimentOptions::Tiny(const std::string& task) {
  ExperimentOptions o = Quick(task);
  o.preset = "tiny";
  o.data.train_episodes = 3;
  o.data.test_episodes = 4;
  o.data.frame_stride = 10;
  o.concept_steps = 300;
  o.lambda_depth_max = 6;
  o.linear_path_points = 12;
  return o;
}

absl::StatusOr<ExperimentResults> RunExperiment(const ExperimentOptions& options) {
  ExperimentOptions o = options;
  if (o.weight_decay < 0) o.weight_decay = pipeline::DefaultWeightDecay(o.encoder.kind);
  const auto t_start = Clock::now();
  if (o.tasks.empty()) return absl::InvalidArgumentError("no tasks");
  if (o.seeds <= 0) return absl::InvalidArgumentError(absl::StrCat("--seeds must be positive, got ", o.seeds));
  if (o.concept_steps <= 0) return absl::InvalidArgumentError("concept-layer steps must be positive");
  std::vector<const sim::TaskSpec*> specs;
  for (const std::string& t : o.tasks) {
    ASSIGN_OR_RETURN(const sim::TaskSpec* s, sim::FindTask(t));
    specs.push_back(s);
  }
  ASSIGN_OR_RETURN(std::unique_ptr<encoder::Encoder> enc, encoder::CreateEncoder(o.encoder));

  ExperimentResults res;
  res.options = o;
  res.encoder_id = enc->id();
  res.encoder_version = enc->version();

  int64_t total = 0;
  for (const sim::TaskSpec* s : specs) total += FramesToEncode(*s, o.data) + o.seeds * SeedUnits(*s, o);
  ProgressBar bar(total, o.progress);

  for (const sim::TaskSpec* spec : specs) {
    const std::string task = spec->id;
    const int m = spec->num_concepts();
    DataOptions dopt = o.data;
    dopt.keep_test_images = !o.vlm_policy.endpoint.empty();
    int last_frames = 0;
    dopt.on_frames = [&](int done, int all) {
      bar.Advance(done - last_frames, absl::StrCat(task, ": rendering + encoding frames ", done, "/", all));
      last_frames = done;
    };
    ASSIGN_OR_RETURN(TaskData data, CollectTaskData(*spec, *enc, dopt));
    const auto t_methods = Clock::now();
    // Fitted for the main layer or for the ablation's conditioned layer.
    bar.SetLabel(absl::StrCat(task, ": conditioning the concept layer's input"));
    ASSIGN_OR_RETURN(const ConditionedInputs inputs, ConditionInputs(data, o.input));

    TaskInfo info = TaskInfoFor(*spec, data, inputs, o);
    ConceptAccuracyResult acc = EmptyAccuracy(task, data, m);
    RETURN_IF_ERROR(RunSeeds(o, data, inputs, &bar, &res, &acc));
    if (!o.vlm_policy.endpoint.empty()) {
      bar.SetLabel(absl::StrCat(task, ": asking the VLM policy at ", o.vlm_policy.endpoint));
      ASSIGN_OR_RETURN(std::vector<VlmPolicyRun> runs, EvaluateVlmPolicy(data, o.vlm_policy));
      for (VlmPolicyRun& run : runs) {
        MethodResult m;
        m.task = task;
        m.method = kVlmPolicy;
        m.history = run.history;
        m.cr = {run.cr};  // asked once: one value, no seeds
        m.step_accuracy = {run.step_accuracy};
        res.methods.push_back(std::move(m));
        res.vlm_policy.push_back(std::move(run));
      }
    }
    res.concept_accuracy.push_back(std::move(acc));
    info.method_seconds = Since(t_methods);
    res.tasks.push_back(std::move(info));
  }
  res.wall_seconds = Since(t_start);
  bar.Finish(absl::StrCat("done in ", ProgressBar::FormatDuration(res.wall_seconds)));
  return res;
}

}  // namespace concepttree::experiment
