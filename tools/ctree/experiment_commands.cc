// ctree experiment: the paper's evaluation protocol on the simulated kitchen (issue 5).
#include <cstdio>
#include <string>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "common/experiment/experiment.h"
#include "common/sim/task.h"
#include "common/sim/variation.h"
#include "common/util/status_macros.h"
#include "tools/ctree/command.h"

namespace concepttree::cli {
namespace {

constexpr char kUsage[] =
    "usage: ctree experiment --task TASK|all [--seeds 5] [--quick] --out DIR\n"
    "                        [--threads 1] [--frame-stride 1] [--window-frames 50] [--concept-steps 1000]\n"
    "                        [--train-episodes 5] [--test-episodes N] [--test-split test|train]\n"
    "                        [--encoder classic|onnx --onnx-model PATH [--onnx-output-layer L]]\n"
    "                        [--no-progress]\n"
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
    "  --frame-stride K    keep every K-th frame of each 50-frame training window\n"
    "  --window-frames N   train on the first N frames of each window only (diagnostic; paper: 50)\n"
    "  --concept-steps S   Adam steps of every concept layer\n"
    "  --encoder onnx      an ONNX image model instead of the classic encoder:\n"
    "                      --onnx-model PATH [--onnx-output-layer NAME] [--onnx-input-size 224]\n"
    "  --test-split train  test on held-out episodes of the training distribution (simulator seeds\n"
    "                      1000..) instead of the test split's unseen variation: a diagnostic\n";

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
    cmd.push_back("--encoder onnx --onnx-model " + o.encoder.model_path);
    if (!o.encoder.output_layer.empty()) cmd.push_back("--onnx-output-layer " + o.encoder.output_layer);
  } else if (enc != "classic") {
    return absl::InvalidArgumentError(absl::StrCat("unknown --encoder '", enc, "' (classic or onnx)"));
  }
  const std::string split = a.Get("test-split", "test");
  ASSIGN_OR_RETURN(o.data.test_split, sim::ParseSplit(split));
  if (o.data.test_split == sim::Split::kTrain) {
    o.data.test_seed_base = 1000;
    cmd.push_back("--test-split train");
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
           kUsage, {"quick", "tiny", "no-progress"}, Experiment}};
}

}  // namespace

CT_REGISTER_COMMANDS(ExperimentCommands);

}  // namespace concepttree::cli
