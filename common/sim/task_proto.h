// A simulated task as the RPC surface's messages (kept out of ct_sim, which has no protos):
//
//   v1::SkillLibrary lib = sim::SkillLibraryProto(sim::GetTask("heat-bread"));
#pragma once

#include "common/sim/task.h"
#include "concepttree/v1/common.pb.h"

namespace concepttree::sim {

// The task's skills (name, verb, arguments) and its expert sequence.
v1::SkillLibrary SkillLibraryProto(const TaskSpec& task);

}  // namespace concepttree::sim
