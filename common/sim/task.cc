#include "common/sim/task.h"

#include <cctype>
#include <cstdio>
#include <cstdlib>

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"

namespace concepttree::sim {
namespace {

// Long by design: the four tasks' data (concepts, skills, expert sequences) as one table.
std::vector<TaskSpec> BuildTasks() {
  std::vector<TaskSpec> tasks;

  TaskSpec fs;
  fs.task_id = TaskId::kFruitsSnacks;
  fs.id = "fruits-snacks";
  fs.name = "Fruits-Snacks";
  fs.skills = {"open(fridge)",          "close(fridge)",         "open(cabinet)",
               "close(cabinet)",        "move(mango, fridge)",   "move(lemon, fridge)",
               "move(orange, fridge)",  "move(cheezit, cabinet)", "move(jello, cabinet)"};
  fs.expert_sequence = {"open(fridge)",          "move(mango, fridge)",   "move(lemon, fridge)",
                        "move(orange, fridge)",  "close(fridge)",         "open(cabinet)",
                        "move(cheezit, cabinet)", "move(jello, cabinet)", "close(cabinet)"};
  fs.concepts = {"round_orange_object_on_counter",  "round_yellow_object_on_counter",
                 "round_green_object_on_counter",   "elongated_red_object_on_counter",
                 "elongated_yellow_object_on_counter", "small_red_box_on_counter",
                 "small_light_box_on_counter",      "round_object_inside_fridge",
                 "elongated_object_inside_fridge",  "round_object_inside_cabinet",
                 "elongated_object_inside_cabinet", "box_object_inside_cabinet",
                 "any_object_on_counter",           "any_object_inside_fridge",
                 "any_object_inside_cabinet",       "fridge_door_open",
                 "cabinet_door_open"};
  fs.skill_loss_weight = 0.1;
  fs.eval_episodes = 10;
  tasks.push_back(fs);

  TaskSpec hb;
  hb.task_id = TaskId::kHeatBread;
  hb.id = "heat-bread";
  hb.name = "Heat-Bread";
  hb.skills = {"open(microwave)", "close(microwave)", "set(switch)", "move(bread, microwave)",
               "move(bread, plate)"};
  hb.expert_sequence = {"open(microwave)", "move(bread, microwave)", "close(microwave)", "set(switch)",
                        "open(microwave)", "move(bread, plate)",     "close(microwave)"};
  hb.concepts = {"microwave_door_open",  "bread_visible",         "bread_on_surface",
                 "bread_inside_microwave", "bread_on_plate",      "plate_visible",
                 "plate_on_surface",     "plate_contains_object", "object_inside_microwave",
                 "object_on_plate",      "object_on_counter"};
  hb.skill_loss_weight = 0.1;
  hb.eval_episodes = 10;
  tasks.push_back(hb);

  TaskSpec co;
  co.task_id = TaskId::kCola;
  co.id = "cola";
  co.name = "Cola";
  co.skills = {"open(fridge)",       "close(fridge)",          "move(ice_cup, table)", "move(milk, fridge)",
               "move(cola, bin)",    "move(straw, ice_cup)",   "pour(cola, ice_cup)"};
  co.expert_sequence = {"open(fridge)",        "move(ice_cup, table)", "close(fridge)",
                        "pour(cola, ice_cup)", "move(straw, ice_cup)", "move(cola, bin)",
                        "open(fridge)",        "move(milk, fridge)",   "close(fridge)"};
  co.concepts = {"fridge_open",          "cup_visible",         "cup_on_surface",
                 "cup_inside_fridge",    "cup_contains_liquid", "can_visible",
                 "can_on_surface",       "bin_visible",         "object_inside_bin",
                 "milk_bottle_visible",  "milk_bottle_on_surface", "milk_bottle_inside_fridge",
                 "object_inside_fridge", "object_on_surface"};
  co.skill_loss_weight = 0.1;
  co.eval_episodes = 10;
  tasks.push_back(co);

  TaskSpec cf;
  cf.task_id = TaskId::kCoffee;
  cf.id = "coffee";
  cf.name = "Coffee";
  cf.skills = {"move(funnel, table)",
               "move(funnel, pot)",
               "pour_preheat(gooseneck_kettle, funnel)",
               "pour(gooseneck_kettle, funnel)",
               "pour(pot, cup)",
               "pour(pot, coffee_cup)",
               "pour(coffee_powder, funnel)",
               "pour(kettle, gooseneck_kettle)"};
  cf.expert_sequence = {"move(funnel, pot)",
                        "pour_preheat(gooseneck_kettle, funnel)",
                        "move(funnel, table)",
                        "pour(pot, cup)",
                        "move(funnel, pot)",
                        "pour(coffee_powder, funnel)",
                        "pour(kettle, gooseneck_kettle)",
                        "pour_preheat(gooseneck_kettle, funnel)",
                        "pour(gooseneck_kettle, funnel)",
                        "move(funnel, table)",
                        "pour(pot, coffee_cup)"};
  cf.concepts = {"funnel_visible",
                 "pot_visible",
                 "kettle_visible",
                 "gooseneck_kettle_visible",
                 "cup_visible",
                 "coffee_cup_visible",
                 "coffee_powder_visible",
                 "funnel_above_pot",
                 "funnel_above_table_surface",
                 "cup_empty",
                 "cup_contains_liquid",
                 "coffee_cup_empty",
                 "cup_contains_dark_liquid",
                 "coffee_cup_contains_liquid",
                 "coffee_cup_contains_dark_liquid",
                 "funnel_empty",
                 "pot_contains_liquid",
                 "pot_empty",
                 "gooseneck_kettle_upright",
                 "gooseneck_kettle_tilted",
                 "gooseneck_kettle_pouring_to_funnel"};
  cf.skill_loss_weight = 0.5;
  cf.eval_episodes = 5;
  tasks.push_back(cf);

  for (auto& t : tasks) t.training_frames = 5 * t.num_steps() * kWindowFrames;
  return tasks;
}

std::string Normalise(std::string_view s) {
  std::string out;
  out.reserve(s.size());
  for (char c : s) out.push_back(c == '_' ? '-' : static_cast<char>(std::tolower(static_cast<unsigned char>(c))));
  return out;
}

std::string Trim(std::string_view s) {
  size_t b = 0, e = s.size();
  while (b < e && std::isspace(static_cast<unsigned char>(s[b]))) ++b;
  while (e > b && std::isspace(static_cast<unsigned char>(s[e - 1]))) --e;
  return std::string(s.substr(b, e - b));
}

}  // namespace

int TaskSpec::SkillIndex(std::string_view skill) const {
  for (size_t i = 0; i < skills.size(); ++i)
    if (skills[i] == skill) return static_cast<int>(i);
  return -1;
}

int TaskSpec::ConceptIndex(std::string_view concept_name) const {
  for (size_t i = 0; i < concepts.size(); ++i)
    if (concepts[i] == concept_name) return static_cast<int>(i);
  return -1;
}

const std::vector<TaskSpec>& AllTasks() {
  static const std::vector<TaskSpec>* tasks = new std::vector<TaskSpec>(BuildTasks());
  return *tasks;
}

absl::StatusOr<const TaskSpec*> FindTask(std::string_view id) {
  const std::string want = Normalise(id);
  std::vector<std::string> known;
  for (const TaskSpec& t : AllTasks()) {
    if (Normalise(t.id) == want || Normalise(t.name) == want) return &t;
    known.push_back(t.id);
  }
  return absl::NotFoundError(absl::StrCat("unknown task '", std::string(id),
                                          "'; known tasks: ", absl::StrJoin(known, ", ")));
}

const TaskSpec& GetTask(std::string_view id) {
  auto t = FindTask(id);
  if (!t.ok()) {
    std::fprintf(stderr, "sim::GetTask: %s\n", std::string(t.status().message()).c_str());
    std::abort();
  }
  return **t;
}

const TaskSpec& GetTask(TaskId id) { return AllTasks()[static_cast<size_t>(id)]; }

absl::StatusOr<SkillCall> ParseSkill(std::string_view skill) {
  const size_t open = skill.find('(');
  const size_t close = skill.rfind(')');
  if (open == std::string_view::npos || close == std::string_view::npos || close < open ||
      close != skill.size() - 1 || open == 0)
    return absl::InvalidArgumentError(
        absl::StrCat("skill '", std::string(skill), "' is not of the form verb(arg) or verb(arg, arg)"));
  SkillCall call;
  call.verb = Trim(skill.substr(0, open));
  std::string_view inner = skill.substr(open + 1, close - open - 1);
  while (true) {
    const size_t comma = inner.find(',');
    std::string arg = Trim(inner.substr(0, comma));
    if (arg.empty())
      return absl::InvalidArgumentError(absl::StrCat("skill '", std::string(skill), "' has an empty argument"));
    call.args.push_back(std::move(arg));
    if (comma == std::string_view::npos) break;
    inner = inner.substr(comma + 1);
  }
  if (call.args.size() > 2)
    return absl::InvalidArgumentError(absl::StrCat("skill '", std::string(skill), "' has more than two arguments"));
  return call;
}

absl::Status CheckSkillInLibrary(const TaskSpec& task, std::string_view skill) {
  if (task.SkillIndex(skill) >= 0) return absl::OkStatus();
  return absl::InvalidArgumentError(absl::StrCat("skill '", std::string(skill), "' is not in the skill library of task ",
                                                 task.id, " (", absl::StrJoin(task.skills, "; "), ")"));
}

}  // namespace concepttree::sim
