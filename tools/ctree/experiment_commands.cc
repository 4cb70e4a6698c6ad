// ctree experiment: the paper's evaluation protocol on the simulated kitchen (issue 5).
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_join.h"
#include "absl/strings/str_split.h"
#include "common/experiment/experiment.h"
#include "common/sim/task.h"
#include "common/sim/variation.h"
#include "common/util/status_macros.h"
#include "common/vlm/chat_client.h"
#include "tools/ctree/client.h"
#include "tools/ctree/command.h"

namespace concepttree::cli {
namespace {

constexpr char kUsage[] =
    "usage: ctree experiment --task TASK|all [--seeds 5] [--quick] --out DIR\n"
    "                        [--threads 1] [--frame-stride 1] [--window-frames 50] [--concept-steps 1000]\n"
    "                        [--train-episodes 5] [--test-episodes N] [--test-split test|train]\n"
    "                        [--encoder classic|onnx --onnx-model PATH [--onnx-output-layer L]\n"
    "                         [--onnx-pooling pyramid|global|flatten]] [--test-seed-base N]\n"
    "                        [--standardize-inputs] [--input-dim 512] [--weight-decay W] [--label-smoothing 0]\n"
    "                        [--decision-concepts choose|held-out|in-sample]\n"
    "                        [--lambdas 0,0.05,0.1,0.2,0.5,1] [--augment 0] [--feature-cache DIR | --no-feature-cache]\n"
    "                        [--vlm-policy-endpoint URL --vlm-policy-model M [--api-key-file F]] [--no-progress]\n"
    "\n"
    "Runs the paper's experiments on the simulated kitchen: per task 5 training episodes and the\n"
    "paper's held-out test episodes (10 / 10 / 10 / 5), the expert skill executed after every\n"
    "decision. Methods, each with and without history: ConceptTree (max depth 7, lambda 0.1;\n"
    "Coffee 0.5), ConceptSLC, VLG-CBM-style, Label-free-CBM-style. Ablations: w/o skill loss,\n"
    "similarity target, max depth 1..10, lambda in {0, .05, .1, .2, .5, 1} x depth 4..10.\n"
    "Interpretability: tree UC/IN/APL vs linear UC/NZW/CPS, per-path concept importance.\n"
    "Interventions: every wrong ConceptTree decision diagnosed and its divergent concept edited.\n"
    "\n"
    "Writes DIR/results.json, DIR/report.md, DIR/depth_ablation.png, DIR/tree_complexity.png,\n"
    "DIR/concept_importance_<task>.png and DIR/tree_<task>.dot/.png. A progress bar on stderr.\n"
    "\n"
    "  --task TASK|all     fruits-snacks, heat-bread, cola, coffee, or all four\n"
    "  --seeds N           experiment seeds 0..N-1 (learner seeds; episodes are shared)\n"
    "  --quick             one task (default heat-bread), 2 seeds, every 5th frame of each\n"
    "                      window, 50 linear path points (about a minute)\n"
    "  --tiny              smaller still, for CI (3 training / 4 test episodes, every 10th frame)\n"
    "  --threads N         threads for rendering and encoding frames\n"
    "  --seed-threads N    experiment seeds run in parallel on N threads (default: one per core)\n"
    "  --frame-stride K    keep every K-th frame of each 50-frame training window\n"
    "  --window-frames N   train on the first N frames of each window only (diagnostic; paper: 50)\n"
    "  --concept-steps S   Adam steps of every concept layer\n"
    "  --encoder onnx      an ONNX image model instead of the classic encoder:\n"
    "                      --onnx-model PATH [--onnx-output-layer NAME] [--onnx-input-size 448]\n"
    "                      [--onnx-extra-input-sizes 448[,...]] (more scales, features appended)\n"
    "                      (default: the last 4-D feature map, pooled as a 1x1 + 2x2 + 3x3 pyramid;\n"
    "                      --onnx-pooling global for channel means only)\n"
    "  --test-seed-base N  test episodes from simulator seeds N.. of the test split (default 0)\n"
    "  --standardize-inputs  the concept layer reads standardised features (wider than --input-dim:\n"
    "                      projected on the leading principal components, folded into W) instead of\n"
    "                      the raw features (the paper's layer, the default; the ablation runs the other)\n"
    "  --input-dim K       at most K principal components for wide features (0: never project)\n"
    "  --no-standardize    with --standardize-inputs: centre but do not scale (a pure PCA rotation)\n"
    "  --weight-decay X    L2 penalty on the concept layer's W (Adam weight_decay; default 0.1 for\n"
    "                      --encoder onnx, 0 for classic: measured, docs/RESULTS.md)\n"
    "  --label-smoothing E train on VLM labels y (1 - E) + E / 2, E in [0, 0.5)\n"
    "  --decision-concepts choose|held-out|in-sample  what the main ConceptTree's tree trains on:\n"
    "                      held-out concept values (each training episode read by a concept layer\n"
    "                      trained on the others, one layer per episode more), the layer's own reading\n"
    "                      of its training frames (the default, the paper's), or the one that decides\n"
    "                      left-out training episodes better; ConceptSLC's head takes the held-out\n"
    "                      values unless in-sample\n"
    "  --lambdas L,...     the skill-loss weights of the lambda sweep (default 0,0.05,0.1,0.2,0.5,1)\n"
    "  --augment K         K colour-jittered, shifted copies of every training frame for the concept layer\n"
    "  --feature-cache DIR encoded features kept between runs, keyed by encoder version and frame\n"
    "                      content (default $XDG_CACHE_HOME/concepttree/features or ~/.cache/...)\n"
    "  --vlm-policy-endpoint URL --vlm-policy-model M  also run the VLM-policy baseline: an\n"
    "                      OpenAI-compatible chat endpoint names the next skill from each test decision\n"
    "                      frame (with history, the previous one too); the key from OPENAI_API_KEY or\n"
    "                      --api-key-file. Without it the baseline is reported as not run.\n"
    "  --test-split train  test on held-out episodes of the training distribution (simulator seeds\n"
    "                      1000..) instead of the test split's unseen variation: a diagnostic\n";

// Long by design: a flat list of the command's flags, each checked where it is read.
absl::Status Experiment(Args& a) {
  const bool quick = a.Bool("quick");
  const bool tiny = a.Bool("tiny");
  const bool no_progress = a.Bool("no-progress");
  const std::string task_flag = a.Get("task", "");
  ASSIGN_OR_RETURN(std::string out, a.Required("out"));
  std::vector<std::string> tasks;
  if (task_flag == "all") {
    for (const auto& t : sim::AllTasks()) tasks.push_back(t.id);
  } else if (!task_flag.empty()) {
    ASSIGN_OR_RETURN(const sim::TaskSpec* t, sim::FindTask(task_flag));
    tasks.push_back(t->id);
  } else if (!quick && !tiny) {
    return absl::InvalidArgumentError("--task is required (a task id or 'all'; --quick defaults to heat-bread)");
  }
  experiment::ExperimentOptions o;
  if (quick || tiny) {
    if (tasks.size() > 1)
      return absl::InvalidArgumentError("--quick runs one task: pass --task with a single task id (or leave it out)");
    const std::string t = tasks.empty() ? "heat-bread" : tasks[0];
    o = tiny ? experiment::ExperimentOptions::Tiny(t) : experiment::ExperimentOptions::Quick(t);
  } else {
    o = experiment::ExperimentOptions::Full(tasks);
  }
  std::vector<std::string> cmd = {"ctree experiment", "--task", tasks.empty() ? o.tasks[0] : task_flag};
  if (quick) cmd.push_back("--quick");
  if (tiny) cmd.push_back("--tiny");
  auto int_flag = [&](const char* name, int* field, int min) -> absl::Status {
    if (!a.Has(name)) return absl::OkStatus();
    ASSIGN_OR_RETURN(int v, a.Int(name, *field));
    if (v < min) return absl::InvalidArgumentError(absl::StrCat("--", name, " must be at least ", min, ", got ", v));
    *field = v;
    cmd.push_back(absl::StrCat("--", name, " ", v));
    return absl::OkStatus();
  };
  RETURN_IF_ERROR(int_flag("seeds", &o.seeds, 1));
  RETURN_IF_ERROR(int_flag("threads", &o.data.threads, 1));
  RETURN_IF_ERROR(int_flag("seed-threads", &o.seed_threads, 1));
  RETURN_IF_ERROR(int_flag("frame-stride", &o.data.frame_stride, 1));
  RETURN_IF_ERROR(int_flag("window-frames", &o.data.window_frames, 1));
  RETURN_IF_ERROR(int_flag("concept-steps", &o.concept_steps, 1));
  RETURN_IF_ERROR(int_flag("train-episodes", &o.data.train_episodes, 1));
  RETURN_IF_ERROR(int_flag("test-episodes", &o.data.test_episodes, 1));
  const std::string enc = a.Get("encoder", "classic");
  if (enc == "onnx") {
    ASSIGN_OR_RETURN(o.encoder.model_path, a.Required("onnx-model"));
    o.encoder.kind = "onnx";
    o.encoder.output_layer = a.Get("onnx-output-layer", "");
    RETURN_IF_ERROR(int_flag("onnx-input-size", &o.encoder.input_size, 1));
    if (a.Has("onnx-extra-input-sizes")) {
      const std::string text = a.Get("onnx-extra-input-sizes", "");
      for (absl::string_view part : absl::StrSplit(text, ',')) {
        int side = 0;
        if (!absl::SimpleAtoi(part, &side) || side < 8 || side > 4096)
          return absl::InvalidArgumentError(absl::StrCat(
              "--onnx-extra-input-sizes takes input sides in [8, 4096] separated by commas (e.g. 448), got '", text,
              "'"));
        o.encoder.extra_input_sizes.push_back(side);
      }
      cmd.push_back("--onnx-extra-input-sizes " + text);
    }
    cmd.push_back("--encoder onnx --onnx-model " + o.encoder.model_path);
    if (!o.encoder.output_layer.empty()) cmd.push_back("--onnx-output-layer " + o.encoder.output_layer);
    if (a.Has("onnx-pooling")) {
      ASSIGN_OR_RETURN(o.encoder.pooling, encoder::ParsePooling(a.Get("onnx-pooling", "")));
      cmd.push_back("--onnx-pooling " + std::string(encoder::PoolingName(o.encoder.pooling)));
    }
  } else if (enc != "classic") {
    return absl::InvalidArgumentError(absl::StrCat("unknown --encoder '", enc, "' (classic or onnx)"));
  }
  const std::string split = a.Get("test-split", "test");
  ASSIGN_OR_RETURN(o.data.test_split, sim::ParseSplit(split));
  if (o.data.test_split == sim::Split::kTrain) {
    o.data.test_seed_base = 1000;
    cmd.push_back("--test-split train");
  }
  if (a.Has("test-seed-base")) {
    if (o.data.test_split == sim::Split::kTrain)
      return absl::InvalidArgumentError("--test-seed-base applies to the test split; --test-split train uses seeds 1000..");
    int base = 0;
    RETURN_IF_ERROR(int_flag("test-seed-base", &base, 0));
    o.data.test_seed_base = static_cast<uint64_t>(base);
  }
  // Encoded features are cached between runs unless told otherwise.
  if (!a.Bool("no-feature-cache")) {
    const char* xdg = std::getenv("XDG_CACHE_HOME");
    const char* home = std::getenv("HOME");
    o.data.feature_cache_dir = a.Get("feature-cache", xdg && *xdg ? std::string(xdg) + "/concepttree/features"
                                                    : home && *home ? std::string(home) + "/.cache/concepttree/features"
                                                                    : "");
  }
  if (a.Bool("standardize-inputs")) {
    o.condition_inputs = true;
    cmd.push_back("--standardize-inputs");
  }
  RETURN_IF_ERROR(int_flag("input-dim", &o.input.max_dim, 0));
  if (a.Has("decision-concepts")) {
    const std::string v = a.Get("decision-concepts", "");
    if (v != "choose" && v != "held-out" && v != "in-sample")
      return absl::InvalidArgumentError(
          absl::StrCat("--decision-concepts: '", v, "' is not choose, held-out or in-sample"));
    o.held_out_decision_concepts = v != "in-sample";
    o.choose_decision_concepts = v == "choose";
    cmd.push_back("--decision-concepts " + v);
  }
  if (a.Bool("no-standardize")) {
    o.input.standardize = false;
    cmd.push_back("--no-standardize");
  }
  RETURN_IF_ERROR(int_flag("augment", &o.data.augment_copies, 0));
  auto double_flag = [&](const char* name, double* field, double lo, double hi) -> absl::Status {
    if (!a.Has(name)) return absl::OkStatus();
    ASSIGN_OR_RETURN(double v, a.Double(name, *field));
    if (!(v >= lo && v < hi))
      return absl::InvalidArgumentError(absl::StrCat("--", name, " must be in [", lo, ", ", hi, "), got ", v));
    *field = v;
    cmd.push_back(absl::StrCat("--", name, " ", v));
    return absl::OkStatus();
  };
  RETURN_IF_ERROR(double_flag("weight-decay", &o.weight_decay, 0.0, 1e6));
  if (a.Has("lambdas")) {
    const std::string list = a.Get("lambdas", "");
    o.lambdas.clear();
    for (absl::string_view part : absl::StrSplit(list, ',')) {
      double v = 0;
      if (!absl::SimpleAtod(part, &v) || !(v >= 0) || !std::isfinite(v))
        return absl::InvalidArgumentError(
            absl::StrCat("--lambdas: '", part, "' is not a non-negative number (a comma-separated list, e.g. 0,0.1,1)"));
      o.lambdas.push_back(v);
    }
    cmd.push_back("--lambdas " + list);
  }
  RETURN_IF_ERROR(double_flag("label-smoothing", &o.label_smoothing, 0.0, 0.5));
  o.vlm_policy.endpoint = a.Get("vlm-policy-endpoint", "");
  o.vlm_policy.model = a.Get("vlm-policy-model", "");
  if (!o.vlm_policy.endpoint.empty()) {
    RETURN_IF_ERROR(vlm::ValidateBaseUrl(o.vlm_policy.endpoint));
    if (o.vlm_policy.model.empty()) return absl::InvalidArgumentError("--vlm-policy-endpoint needs --vlm-policy-model");
    ASSIGN_OR_RETURN(o.vlm_policy.api_key, ApiKeyFromFlags(a));
    cmd.push_back(absl::StrCat("--vlm-policy-endpoint ", o.vlm_policy.endpoint, " --vlm-policy-model ", o.vlm_policy.model));
  } else if (!o.vlm_policy.model.empty()) {
    return absl::InvalidArgumentError("--vlm-policy-model needs --vlm-policy-endpoint");
  }
  RETURN_IF_ERROR(a.CheckAllUsed());
  cmd.push_back("--out " + out);
  o.progress = !no_progress;
  o.command_line = absl::StrJoin(cmd, " ");
  ASSIGN_OR_RETURN(experiment::ExperimentResults r, experiment::RunExperiment(o));
  RETURN_IF_ERROR(experiment::WriteOutputs(r, out));
  std::printf("wrote %s/results.json and %s/report.md (%.1f s)\n", out.c_str(), out.c_str(), r.wall_seconds);
  for (const auto& m : r.methods) {
    double mean = 0;
    int n = 0;
    for (double x : m.cr) mean += x, ++n;
    std::printf("  %-14s %-22s %-9s CR %.3f\n", m.task.c_str(), m.method.c_str(),
                m.history ? "history" : "no-history", n ? mean / n : 0.0);
  }
  return absl::OkStatus();
}

std::vector<Command> ExperimentCommands() {
  return {{"experiment", "", "run the paper's experiments on the simulated kitchen (results.json, report.md, plots)",
           kUsage, {"quick", "tiny", "no-progress", "standardize-inputs", "no-feature-cache", "no-standardize"}, Experiment}};
}

}  // namespace

CT_REGISTER_COMMANDS(ExperimentCommands);

}  // namespace concepttree::cli
