// The paper's four kitchen tasks (App. H, Table "Task settings"; App. A.3, Table
// "Finalized task-specific concept sets"): skill library, expert execution sequence and
// concept set, names exactly as printed and in the printed order.
//
//   const TaskSpec& t = GetTask("heat-bread");          // known id (aborts otherwise)
//   ASSIGN_OR_RETURN(const TaskSpec* u, FindTask(flag));  // user input: NotFound on a typo
//   for (const std::string& skill : t.expert_sequence) ...
//   int k = t.ConceptIndex("bread_inside_microwave");      // -1 if absent
//
// Thread-safety: the task table is immutable after first use; every function is safe to
// call concurrently.
#pragma once

#include <string>
#include <string_view>
#include <vector>

#include "absl/status/statusor.h"

namespace concepttree::sim {

// Camera and window constants (paper App. H, A.4): 1280x720 RGB at 10 Hz, the first 50
// frames after each skill starts form the skill's window; frame 0 is the decision frame.
// A simulated skill plays kSkillFrames frames (10 s): the window shows the approach and the
// grasp, and the skill's visible effect falls after it (docs/SIMULATOR.md, "Skill windows").
inline constexpr int kFrameWidth = 1280;
inline constexpr int kFrameHeight = 720;
inline constexpr int kWindowFrames = 50;
inline constexpr int kSkillFrames = 100;
inline constexpr double kFrameRateHz = 10.0;
// Everything task-relevant is drawn inside the centre square the pipeline keeps.
inline constexpr int kCropX0 = (kFrameWidth - kFrameHeight) / 2;  // 280
inline constexpr int kCropX1 = kCropX0 + kFrameHeight;             // 1000

enum class TaskId { kFruitsSnacks, kHeatBread, kCola, kCoffee };

struct TaskSpec {
  TaskId task_id;
  std::string id;    // kebab-case: "fruits-snacks", "heat-bread", "cola", "coffee"
  std::string name;  // as the paper prints it: "Fruits-Snacks"
  std::vector<std::string> skills;           // the skill library, paper order
  std::vector<std::string> expert_sequence;  // the expert execution sequence
  std::vector<std::string> concepts;         // the finalized concept set, paper order
  double skill_loss_weight = 0.1;            // λ of BCE + λ·CE (paper: 0.5 for Coffee)
  int max_depth = 7;                         // the tree's maximum depth (paper: 7 for every task)
  int eval_episodes = 10;                    // robot evaluation episodes in the paper
  int training_frames = 0;                   // 5 episodes x steps x 50 (paper App. H)

  int num_steps() const { return static_cast<int>(expert_sequence.size()); }
  int num_concepts() const { return static_cast<int>(concepts.size()); }
  int SkillIndex(std::string_view skill) const;      // index into skills, -1 if absent
  int ConceptIndex(std::string_view concept_name) const;  // index into concepts, -1 if absent
};

// The four tasks in the paper's order.
const std::vector<TaskSpec>& AllTasks();

// Lookup by id. Accepts the kebab-case id, the paper's name, any case, '_' for '-'
// ("Heat-Bread", "heat_bread"). NotFound lists the known ids.
absl::StatusOr<const TaskSpec*> FindTask(std::string_view id);
// For ids known to be valid (constants in code): aborts with a message on an unknown id.
const TaskSpec& GetTask(std::string_view id);
const TaskSpec& GetTask(TaskId id);

// A skill name split into verb and arguments: "move(mango, fridge)" -> {"move",
// {"mango", "fridge"}}. InvalidArgument on anything that is not verb(arg[, arg]).
struct SkillCall {
  std::string verb;
  std::vector<std::string> args;
};
absl::StatusOr<SkillCall> ParseSkill(std::string_view skill);

// InvalidArgument unless `skill` is in the task's library; the message lists the library.
absl::Status CheckSkillInLibrary(const TaskSpec& task, std::string_view skill);

}  // namespace concepttree::sim
