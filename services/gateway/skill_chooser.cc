#include "services/gateway/skill_chooser.h"

#include "absl/strings/str_cat.h"

namespace concepttree::services {
namespace {

class AutonomousChooser : public SkillChooser {
 public:
  absl::StatusOr<std::string> Choose(const std::string&, v1::StepOutcome* out) override {
    return out->predicted_skill();
  }
};

class RecordChooser : public SkillChooser {
 public:
  bool wants_decision() const override { return false; }
  bool checks_frame_age() const override { return false; }
  absl::StatusOr<std::string> Choose(const std::string& expected, v1::StepOutcome*) override { return expected; }
};

class EvaluationChooser : public SkillChooser {
 public:
  EvaluationChooser(GatewayState* state, Episode* e) : state_(state), e_(e) {}
  absl::StatusOr<std::string> Choose(const std::string& expected, v1::StepOutcome* out) override {
    const int step = out->step();
    const bool correct = out->predicted_skill() == expected;
    out->set_correct(correct);
    std::lock_guard<std::mutex> lock(state_->mu);
    if (correct && e_->report.correct_prefix() == step) e_->report.set_correct_prefix(step + 1);
    if (!correct) {
      e_->report.set_mistakes(e_->report.mistakes() + 1);
      v1::EpisodeEvent ev = state_->EventFor(*e_, v1::EPISODE_EVENT_MISMATCH, step,
                                             absl::StrCat("predicted '", out->predicted_skill(), "', expected '",
                                                          expected, "'; recorded, executing the expected skill"));
      ev.set_skill(expected);
      ev.set_decision_id(out->decision_id());
      state_->EmitLocked(std::move(ev));
    }
    return expected;
  }

 private:
  GatewayState* state_;
  Episode* e_;
};

class SupervisedChooser : public SkillChooser {
 public:
  SupervisedChooser(GatewayState* state, Episode* e, std::function<bool()> client_gone)
      : state_(state), e_(e), client_gone_(std::move(client_gone)) {}
  absl::StatusOr<std::string> Choose(const std::string&, v1::StepOutcome* out) override {
    std::unique_lock<std::mutex> lock(state_->mu);
    Open(*out);
    absl::StatusOr<std::string> verdict = AwaitLocked(lock);
    e_->awaiting = false;
    e_->phase = RunnerPhase::kRunning;
    if (!verdict.ok()) return verdict.status();
    out->set_overridden(e_->verdict_overridden);
    if (!e_->verdict_note.empty()) out->set_reason(e_->verdict_note);
    return verdict;
  }

 private:
  // Publishes the pending decision: Approve / Override / Step may answer from now on.
  void Open(const v1::StepOutcome& out) {
    e_->awaiting = true;
    e_->verdict_busy = false;
    e_->pending_decision = out.decision_id();
    e_->pending_skill = out.predicted_skill();
    e_->verdict_skill.reset();
    e_->verdict_overridden = false;
    e_->phase = RunnerPhase::kAwaitingVerdict;
    const std::string why =
        out.gated() ? absl::StrCat(" (below the uncertainty gate: min margin ", out.min_margin(), ", path confidence ",
                                   out.path_confidence(), ")")
                    : "";
    v1::EpisodeEvent ev = state_->EventFor(*e_, v1::EPISODE_EVENT_AWAITING_APPROVAL, out.step(),
                                           absl::StrCat("predicted '", out.predicted_skill(), "'", why,
                                                        "; Approve, Override or Step"));
    ev.set_skill(out.predicted_skill());
    ev.set_decision_id(out.decision_id());
    state_->EmitLocked(std::move(ev));
  }

  // Until a verdict, a stop, or the approval deadline; an Override being stored is waited
  // for even past a stop or the deadline (its outcome is the operator's answer).
  absl::StatusOr<std::string> AwaitLocked(std::unique_lock<std::mutex>& lock) {
    const auto deadline = state_->Now() + std::chrono::milliseconds(e_->approval_timeout_ms);
    while (!e_->verdict_skill) {
      const bool busy = e_->verdict_busy;
      if (!busy) {
        const std::string stop = state_->StopReasonLocked(*e_, client_gone_);
        if (!stop.empty()) return absl::FailedPreconditionError(stop);
        if (state_->Now() >= deadline)
          return absl::DeadlineExceededError(
              absl::StrCat("no approval or override within ", e_->approval_timeout_ms, " ms"));
      }
      const auto wake = busy ? state_->Now() + GatewayState::kMaxSleep : deadline;
      state_->WaitLocked(lock, wake, [&] {
        return e_->verdict_skill.has_value() || e_->verdict_busy != busy ||
               (!busy && !state_->StopReasonLocked(*e_, client_gone_).empty());
      });
    }
    return *e_->verdict_skill;
  }

  GatewayState* state_;
  Episode* e_;
  std::function<bool()> client_gone_;
};

// Uncertainty gating (RunEpisodeRequest.gate): a decision the runner marked gated goes to the
// operator as in supervised mode; the others run as in autonomous mode.
class GatedChooser : public SkillChooser {
 public:
  explicit GatedChooser(std::unique_ptr<SkillChooser> operator_chooser) : operator_(std::move(operator_chooser)) {}
  absl::StatusOr<std::string> Choose(const std::string& expected, v1::StepOutcome* out) override {
    if (out->gated()) return operator_->Choose(expected, out);
    return out->predicted_skill();
  }

 private:
  std::unique_ptr<SkillChooser> operator_;
};

bool Gates(const v1::UncertaintyGate& g) { return g.min_margin() > 0 || g.min_confidence() > 0; }

}  // namespace

std::unique_ptr<SkillChooser> MakeSkillChooser(GatewayState* state, Episode* e, std::function<bool()> client_gone) {
  const bool gated_mode = e->mode == v1::EPISODE_MODE_SUPERVISED || e->mode == v1::EPISODE_MODE_AUTONOMOUS;
  if (gated_mode && Gates(e->request.gate()))
    return std::make_unique<GatedChooser>(std::make_unique<SupervisedChooser>(state, e, std::move(client_gone)));
  switch (e->mode) {
    case v1::EPISODE_MODE_EVALUATION: return std::make_unique<EvaluationChooser>(state, e);
    case v1::EPISODE_MODE_SUPERVISED: return std::make_unique<SupervisedChooser>(state, e, std::move(client_gone));
    case v1::EPISODE_MODE_RECORD: return std::make_unique<RecordChooser>();
    default: return std::make_unique<AutonomousChooser>();
  }
}

}  // namespace concepttree::services
