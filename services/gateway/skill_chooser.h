// The skill an episode executes at a step, one chooser per mode:
//   autonomous  the policy's prediction;
//   evaluation  the expert's skill (a mismatch with the prediction is recorded);
//   supervised  the operator's verdict: Approve (the prediction), Override (another skill)
//               or Step, awaited up to approval_timeout_ms;
//   record      the expert's skill, without a decision.
#pragma once

#include <functional>
#include <memory>
#include <string>

#include "absl/status/statusor.h"
#include "services/gateway/gateway_state.h"

namespace concepttree::services {

class SkillChooser {
 public:
  virtual ~SkillChooser() = default;
  // Whether the policy decides first (the decision is in out->predicted_skill()).
  virtual bool wants_decision() const { return true; }
  // Whether the decision frame must have been younger than max_frame_age_ms when the decision
  // was made (every mode that decides, supervised included; not a recording, which follows
  // the expert and decides nothing).
  virtual bool checks_frame_age() const { return true; }
  // The skill for step out->step(); `expected` is the expert's ("" past its end). An error
  // ends the episode; its message becomes the end reason.
  virtual absl::StatusOr<std::string> Choose(const std::string& expected, v1::StepOutcome* out) = 0;
};

// Called without state->mu held; the choosers take it as needed.
std::unique_ptr<SkillChooser> MakeSkillChooser(GatewayState* state, Episode* episode,
                                               std::function<bool()> client_gone);

}  // namespace concepttree::services
