// ctree store put-skills | skills: a lab's own task — its skill library, expert sequence and
// training defaults — from a JSON file into the store, and back. (`ctree store init-task`
// registers the simulated tasks.)
//
//   {"skills": ["open(microwave)", "move(bread, microwave)", ...],
//    "expert_sequence": ["open(microwave)", "move(bread, microwave)", ...],
//    "skill_loss_weight": 0.1, "max_depth": 7}
#include <cstdio>

#include "absl/strings/ascii.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "absl/strings/str_split.h"
#include "common/concept_set/grammar.h"
#include "common/util/csv.h"
#include "common/util/status_macros.h"
#include "concepttree/v1/store.grpc.pb.h"
#include "nlohmann/json.hpp"
#include "services/common/rpc.h"
#include "tools/ctree/client.h"
#include "tools/ctree/command.h"

namespace concepttree::cli {
namespace {

using nlohmann::json;
using services::Call;
using services::MakeChannel;
using Store = v1::StoreService::StubInterface;

absl::StatusOr<std::vector<std::string>> Strings(const json& j, const std::string& key, const std::string& file) {
  std::vector<std::string> out;
  if (!j.contains(key)) return out;
  if (!j[key].is_array()) return absl::InvalidArgumentError(absl::StrCat(file, ": '", key, "' must be an array"));
  for (size_t i = 0; i < j[key].size(); ++i) {
    if (!j[key][i].is_string())
      return absl::InvalidArgumentError(absl::StrCat(file, ": ", key, "[", i, "] must be a string"));
    out.push_back(j[key][i].get<std::string>());
  }
  return out;
}

// The library of a skills file; the store checks duplicates and the expert sequence.
absl::StatusOr<v1::SkillLibrary> LibraryFromFile(const std::string& task, const std::string& file) {
  ASSIGN_OR_RETURN(const std::string text, util::ReadFile(file));
  const json j = json::parse(text, nullptr, /*allow_exceptions=*/false);
  if (j.is_discarded() || !j.is_object()) return absl::InvalidArgumentError(absl::StrCat(file, ": not a JSON object"));
  for (const auto& [key, value] : j.items()) {
    if (key != "skills" && key != "expert_sequence" && key != "skill_loss_weight" && key != "max_depth")
      return absl::InvalidArgumentError(absl::StrCat(file, ": unknown field '", key.substr(0, 60),
                                                     "' (fields: skills, expert_sequence, skill_loss_weight, max_depth)"));
  }
  ASSIGN_OR_RETURN(const std::vector<std::string> skills, Strings(j, "skills", file));
  ASSIGN_OR_RETURN(const std::vector<std::string> expert, Strings(j, "expert_sequence", file));
  if (skills.empty()) return absl::InvalidArgumentError(absl::StrCat(file, ": 'skills' is missing or empty"));
  v1::SkillLibrary lib;
  lib.set_task(task);
  for (const std::string& name : skills) {
    RETURN_IF_ERROR(concept_set::ObjectsOfSkills({name}).status());  // verb(object, ...)
    v1::Skill* s = lib.add_skills();
    s->set_name(name);
    const size_t open = name.find('(');
    s->set_verb(name.substr(0, open));
    for (absl::string_view arg : absl::StrSplit(name.substr(open + 1, name.size() - open - 2), ','))
      s->add_args(std::string(absl::StripAsciiWhitespace(arg)));
  }
  for (const std::string& e : expert) lib.add_expert_sequence(e);
  if (j.contains("skill_loss_weight")) {
    if (!j["skill_loss_weight"].is_number() || !(j["skill_loss_weight"].get<double>() >= 0))
      return absl::InvalidArgumentError(absl::StrCat(file, ": 'skill_loss_weight' must be a number >= 0"));
    lib.mutable_training_defaults()->set_skill_loss_weight(j["skill_loss_weight"].get<double>());
  }
  if (j.contains("max_depth")) {
    if (!j["max_depth"].is_number_integer() || j["max_depth"].get<int>() < 1 || j["max_depth"].get<int>() > 32)
      return absl::InvalidArgumentError(absl::StrCat(file, ": 'max_depth' must be an integer in [1, 32]"));
    lib.mutable_training_defaults()->set_max_depth(j["max_depth"].get<int>());
  }
  return lib;
}

void PrintLibrary(const v1::SkillLibrary& lib) {
  std::vector<std::string> skills;
  for (const v1::Skill& s : lib.skills()) skills.push_back(s.name());
  std::printf("task %s: %d skills: %s\n", lib.task().c_str(), lib.skills_size(), absl::StrJoin(skills, "; ").c_str());
  std::printf("  expert sequence: %s\n",
              lib.expert_sequence().empty() ? "(none)" : absl::StrJoin(lib.expert_sequence(), " -> ").c_str());
  if (lib.has_training_defaults()) {
    const v1::TrainingDefaults& d = lib.training_defaults();
    std::printf("  training defaults: lambda %s, max depth %s\n",
                d.has_skill_loss_weight() ? absl::StrCat(d.skill_loss_weight()).c_str() : "0.1 (unset)",
                d.has_max_depth() ? absl::StrCat(d.max_depth()).c_str() : "7 (unset)");
  }
}

absl::Status PutSkills(Args& a) {
  ASSIGN_OR_RETURN(StackAddresses addr, AddressesFromFlags(a));
  const int dl = ClientDeadline(a);
  ASSIGN_OR_RETURN(const std::string task, a.Required("task"));
  ASSIGN_OR_RETURN(const std::string file, a.Required("skills"));
  RETURN_IF_ERROR(a.CheckAllUsed());
  v1::PutSkillLibraryRequest req;
  ASSIGN_OR_RETURN(*req.mutable_library(), LibraryFromFile(task, file));
  auto store = v1::StoreService::NewStub(MakeChannel(addr.store));
  ASSIGN_OR_RETURN(v1::PutSkillLibraryResponse r, Call("store.PutSkillLibrary", dl, *store, &Store::PutSkillLibrary, req));
  std::printf("stored the skill library of %s\n", task.c_str());
  PrintLibrary(r.library());
  return absl::OkStatus();
}

absl::Status Skills(Args& a) {
  ASSIGN_OR_RETURN(StackAddresses addr, AddressesFromFlags(a));
  const int dl = ClientDeadline(a);
  v1::GetSkillLibraryRequest req;
  ASSIGN_OR_RETURN(std::string task, a.Required("task"));
  req.set_task(task);
  RETURN_IF_ERROR(a.CheckAllUsed());
  auto store = v1::StoreService::NewStub(MakeChannel(addr.store));
  ASSIGN_OR_RETURN(v1::GetSkillLibraryResponse r, Call("store.GetSkillLibrary", dl, *store, &Store::GetSkillLibrary, req));
  PrintLibrary(r.library());
  return absl::OkStatus();
}

const char* const kAddr = kStoreAddressHelp;

std::vector<Command> TaskCommands() {
  return {
      {"store", "put-skills", "store a task's skill library, expert sequence and training defaults from a JSON file",
       std::string("usage: ctree store put-skills --task T --skills FILE\n"
                   "  FILE: {\"skills\": [\"open(microwave)\", ...], \"expert_sequence\": [...],\n"
                   "         \"skill_loss_weight\": 0.1, \"max_depth\": 7}  (the last three optional)\n"
                   "  Replaces the task's stored library.\n") + kAddr,
       {}, PutSkills},
      {"store", "skills", "a task's stored skill library", std::string("usage: ctree store skills --task T\n") + kAddr,
       {}, Skills},
  };
}

}  // namespace

CT_REGISTER_COMMANDS(TaskCommands);

}  // namespace concepttree::cli
