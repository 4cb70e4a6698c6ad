#include "common/sim/task_proto.h"

namespace concepttree::sim {

v1::SkillLibrary SkillLibraryProto(const TaskSpec& task) {
  v1::SkillLibrary lib;
  lib.set_task(task.id);
  for (const std::string& name : task.skills) {
    v1::Skill* sk = lib.add_skills();
    sk->set_name(name);
    if (absl::StatusOr<SkillCall> call = ParseSkill(name); call.ok()) {
      sk->set_verb(call->verb);
      for (const std::string& a : call->args) sk->add_args(a);
    }
  }
  for (const std::string& name : task.expert_sequence) lib.add_expert_sequence(name);
  lib.mutable_training_defaults()->set_skill_loss_weight(task.skill_loss_weight);
  lib.mutable_training_defaults()->set_max_depth(task.max_depth);
  return lib;
}

}  // namespace concepttree::sim
