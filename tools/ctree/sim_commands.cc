// ctree sim tasks | record | show — the simulated kitchen from the command line.
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <iostream>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "common/image/image.h"
#include "common/sim/concepts.h"
#include "common/sim/episode.h"
#include "common/sim/episode_io.h"
#include "common/sim/render.h"
#include "common/sim/scene.h"
#include "common/sim/state.h"
#include "common/sim/task.h"
#include "common/util/csv.h"
#include "common/util/status_macros.h"
#include "nlohmann/json.hpp"
#include "tools/ctree/command.h"

namespace concepttree::cli {
namespace {

using sim::Split;

absl::StatusOr<const sim::TaskSpec*> TaskFlag(Args& a) {
  ASSIGN_OR_RETURN(std::string id, a.Required("task"));
  auto t = sim::FindTask(id);
  if (!t.ok()) return absl::InvalidArgumentError(absl::StrCat("--task: ", t.status().message()));
  return *t;
}

absl::StatusOr<uint64_t> SeedFlag(Args& a, int fallback) {
  ASSIGN_OR_RETURN(int seed, a.Int("seed", fallback));
  if (seed < 0) return absl::InvalidArgumentError("--seed must be >= 0");
  return static_cast<uint64_t>(seed);
}

absl::Status Tasks(Args& a) {
  const bool json = a.Bool("json");
  RETURN_IF_ERROR(a.CheckAllUsed());
  if (json) {
    nlohmann::ordered_json out = nlohmann::ordered_json::array();
    for (const auto& t : sim::AllTasks())
      out.push_back({{"id", t.id},
                     {"name", t.name},
                     {"skills", t.skills},
                     {"expert_sequence", t.expert_sequence},
                     {"concepts", t.concepts},
                     {"skill_loss_weight", t.skill_loss_weight},
                     {"eval_episodes", t.eval_episodes},
                     {"training_frames", t.training_frames}});
    std::cout << out.dump(2) << "\n";
    return absl::OkStatus();
  }
  for (const auto& t : sim::AllTasks()) {
    std::cout << t.id << " (" << t.name << "): " << t.num_steps() << " steps, " << t.num_concepts()
              << " concepts, lambda " << t.skill_loss_weight << ", " << t.eval_episodes << " evaluation episodes\n";
    std::cout << "  skills:   " << absl::StrJoin(t.skills, "; ") << "\n";
    std::cout << "  expert:   ";
    for (int k = 0; k < t.num_steps(); ++k) std::cout << (k ? " -> " : "") << t.expert_sequence[k];
    std::cout << "\n  concepts: " << absl::StrJoin(t.concepts, ", ") << "\n\n";
  }
  return absl::OkStatus();
}

absl::Status Record(Args& a) {
  ASSIGN_OR_RETURN(const sim::TaskSpec* task, TaskFlag(a));
  ASSIGN_OR_RETURN(int episodes, a.Int("episodes", 5));
  if (episodes <= 0) return absl::InvalidArgumentError("--episodes must be positive");
  ASSIGN_OR_RETURN(Split split, sim::ParseSplit(a.Get("split", "train")));
  ASSIGN_OR_RETURN(uint64_t seed, SeedFlag(a, 0));
  ASSIGN_OR_RETURN(std::string out, a.Required("out"));
  const bool full = a.Bool("full-frames");
  const std::string format = a.Get("format", "png");
  if (format != "png" && format != "jpeg")
    return absl::InvalidArgumentError(absl::StrCat("--format must be png or jpeg, got '", format, "'"));
  RETURN_IF_ERROR(a.CheckAllUsed());

  sim::EpisodeOptions opt;
  opt.frames = full ? sim::FrameStorage::kFull : sim::FrameStorage::kCropped;
  sim::EpisodeWriteOptions wo;
  wo.format = format == "png" ? image::ImageFormat::kPng : image::ImageFormat::kJpeg;
  for (int i = 0; i < episodes; ++i) {
    const auto t0 = std::chrono::steady_clock::now();
    const uint64_t s = seed + static_cast<uint64_t>(i);
    ASSIGN_OR_RETURN(sim::Episode ep, sim::GenerateEpisode(task->id, split, s, opt));
    ep.provenance.note = absl::StrCat("ctree sim record --task ", task->id, " --split ", std::string(sim::SplitName(split)),
                                      " --seed ", s, full ? " --full-frames" : "");
    const std::string dir =
        (std::filesystem::path(out) / absl::StrFormat("%s-%s-%04d", task->id, std::string(sim::SplitName(split)), s)).string();
    RETURN_IF_ERROR(sim::WriteEpisodeDir(ep, dir, wo));
    const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    std::printf("%s: %d skills, %d frames (%s %dx%d), goal %s, %.1f s\n", dir.c_str(), static_cast<int>(ep.windows.size()),
                ep.num_frames(), std::string(sim::FrameStorageName(ep.storage)).c_str(), ep.frame_width, ep.frame_height,
                ep.goal_reached ? "reached" : "not reached", secs);
  }
  return absl::OkStatus();
}

absl::Status Show(Args& a) {
  ASSIGN_OR_RETURN(const sim::TaskSpec* task, TaskFlag(a));
  ASSIGN_OR_RETURN(int step, a.Int("step", 1));
  ASSIGN_OR_RETURN(Split split, sim::ParseSplit(a.Get("split", "train")));
  ASSIGN_OR_RETURN(uint64_t seed, SeedFlag(a, 0));
  ASSIGN_OR_RETURN(int frame, a.Int("frame", 0));
  ASSIGN_OR_RETURN(std::string out, a.Required("out"));
  const bool crop = a.Bool("crop");
  const bool clean = a.Bool("clean");
  RETURN_IF_ERROR(a.CheckAllUsed());
  const int steps = task->num_steps();
  if (step < 1 || step > steps + 1)
    return absl::InvalidArgumentError(absl::StrCat("--step must be in 1..", steps + 1, " for task ", task->id, " (", steps,
                                                   " skills; ", steps + 1, " is the scene after the last one)"));
  if (frame < 0 || frame >= sim::kSkillFrames)
    return absl::InvalidArgumentError(absl::StrCat("--frame must be in 0..", sim::kSkillFrames - 1, " (0..",
                                                   sim::kWindowFrames - 1, " is the skill's window)"));
  if (frame > 0 && step == steps + 1)
    return absl::InvalidArgumentError("--frame needs a step with a skill; the scene after the last skill has none");

  sim::Variation variation = sim::SampleVariation(task->task_id, split, seed);
  if (clean) variation.noise_sigma = 0.f;
  const sim::SceneModel model(task->task_id, variation);
  const sim::Renderer renderer(model.layout(), model.variation());
  sim::State state = sim::State::Initial(task->task_id);
  for (int k = 0; k + 1 < step; ++k) {
    ASSIGN_OR_RETURN(state, state.Apply(task->expert_sequence[k]));
  }
  sim::ScenePose pose = model.RestPose(state);
  std::string what = absl::StrCat("decision frame before step ", step);
  if (step <= steps) {
    const std::string& skill = task->expert_sequence[step - 1];
    ASSIGN_OR_RETURN(sim::State next, state.Apply(skill));
    pose = model.WindowPose(state, skill, next, frame);
    what = frame == 0 ? absl::StrCat(what, " (expert skill: ", skill, ")")
                      : absl::StrCat("frame ", frame, frame < sim::kWindowFrames ? " (in the window)" : " (after the window)",
                                     " of step ", step, " (", skill, ")");
  }
  // Frame keys as the episode generator and the live cell use them: window frames 50k + f,
  // frames after the window from a separate range.
  const uint64_t key = frame < sim::kWindowFrames
                           ? static_cast<uint64_t>((step - 1) * sim::kWindowFrames + frame)
                           : 2000000000ull + static_cast<uint64_t>((step - 1) * sim::kSkillFrames + frame);
  cv::Mat img = renderer.Render(pose, key);
  if (crop) {
    ASSIGN_OR_RETURN(image::PreprocessedFrame p, image::Preprocess(img));
    img = p.image;
  }
  image::EncodeOptions eo;
  const std::string ext = std::filesystem::path(out).extension().string();
  if (ext == ".jpg" || ext == ".jpeg") eo.format = image::ImageFormat::kJpeg;
  ASSIGN_OR_RETURN(std::string bytes, image::EncodeImage(img, eo));
  RETURN_IF_ERROR(util::WriteFile(out, bytes));
  std::printf("%s: %s of %s (%s split, seed %llu), %dx%d\n  state: %s\n", out.c_str(), what.c_str(), task->id.c_str(),
              std::string(sim::SplitName(split)).c_str(), static_cast<unsigned long long>(seed), img.cols, img.rows,
              state.DebugString().c_str());
  const sim::ConceptTruth truth = sim::EvaluateConcepts(model.layout(), pose);
  std::printf("  ground truth:\n");
  for (int k = 0; k < task->num_concepts(); ++k)
    std::printf("    %-38s %d%s\n", task->concepts[k].c_str(), truth.value[k],
                truth.value[k] && truth.salience[k] < 0.99f ? absl::StrFormat("  (salience %.2f)", truth.salience[k]).c_str() : "");
  return absl::OkStatus();
}

}  // namespace

std::vector<Command> SimCommands() {
  return {
      {"sim", "tasks", "list the simulated tasks: skills, expert sequences, concepts",
       "usage: ctree sim tasks [--json]\n"
       "  The paper's four tasks (App. H \"Task settings\", App. A.3 concept sets): skill library, expert\n"
       "  execution sequence, concept set in the paper's order, lambda, evaluation episodes.\n",
       {"json"}, Tasks},
      {"sim", "record", "record simulated episodes into episode directories",
       "usage: ctree sim record --task TASK --episodes N --split train|test --seed S --out DIR\n"
       "                        [--full-frames] [--format png|jpeg]\n"
       "  Runs the task's expert sequence N times (seeds S, S+1, ...) and writes one directory per episode,\n"
       "  DIR/<task>-<split>-<seed>/ with episode.json and frames/NNNNNN.png (docs/EPISODE_FORMAT.md).\n"
       "  Each skill plays 100 frames at 10 Hz and its first 50 are its window; frames are the 256x256 centre-crop-resized images the\n"
       "  pipeline sees, or the raw 1280x720 side-camera frames with --full-frames. Labels come from the\n"
       "  simulated VLM annotator (frame 0 of each window, copied), similarity scores from the simulated\n"
       "  CLIP stand-in; both are marked \"simulated\" in episode.json, with their error rates.\n"
       "  The test split uses lighting, placements and distractor objects never seen in training.\n",
       {"full-frames"}, Record},
      {"sim", "show", "render one frame of a simulated task",
       "usage: ctree sim show --task TASK --step K --out frame.png [--split train|test] [--seed S]\n"
       "                      [--frame F] [--crop] [--clean]\n"
       "  The decision frame before step K (1-based; K = steps+1 shows the scene after the last skill) of\n"
       "  an expert episode with seed S (default 0), as the side camera sees it (1280x720; --crop: the\n"
       "  256x256 model input). --frame F (0..99) shows frame F of step K's skill instead (0..49: its window). Prints\n"
       "  the symbolic state and each concept's ground truth. --clean leaves out the sensor noise (much\n"
       "  smaller PNGs, for documentation); everything else is the episode's variation.\n",
       {"crop", "clean"}, Show},
  };
}

CT_REGISTER_COMMANDS(SimCommands);

}  // namespace concepttree::cli
