#include "services/policy/policy_core.h"

#include <algorithm>
#include <chrono>
#include <cmath>

#include "absl/strings/str_cat.h"
#include "common/model/path_confidence.h"
#include "common/tree/counterfactual.h"
#include "common/tree/diagnosis.h"
#include "common/tree/export.h"
#include "common/util/elapsed.h"
#include "common/util/status_macros.h"
#include "common/util/uuid.h"
#include "services/common/timestamp.h"

namespace concepttree::services {
namespace {


// Concept values in the model's order; names, when given, must match the model's set.
absl::StatusOr<Eigen::VectorXd> AlignConcepts(const v1::ConceptVector& v, const pipeline::ConceptTreePolicy& p,
                                              const std::string& what) {
  const auto& names = p.concept_names();
  const int m = static_cast<int>(names.size());
  Eigen::VectorXd c(m);
  if (v.names_size() == 0) {
    if (v.values_size() != m)
      return absl::InvalidArgumentError(
          absl::StrCat(what, " has ", v.values_size(), " values; the model has ", m, " concepts"));
    for (int k = 0; k < m; ++k) c(k) = v.values(k);
  } else {
    if (v.names_size() != v.values_size())
      return absl::InvalidArgumentError(absl::StrCat(what, " has ", v.names_size(), " names but ", v.values_size(),
                                                     " values"));
    std::vector<bool> seen(m, false);
    for (int i = 0; i < v.names_size(); ++i) {
      int k = 0;
      while (k < m && names[k] != v.names(i)) ++k;
      if (k == m)
        return absl::InvalidArgumentError(absl::StrCat(what, ": concept '", v.names(i), "' is not in the model's set"));
      c(k) = v.values(i);
      seen[k] = true;
    }
    for (int k = 0; k < m; ++k)
      if (!seen[k]) return absl::InvalidArgumentError(absl::StrCat(what, ": concept '", names[k], "' is missing"));
  }
  for (int k = 0; k < m; ++k)
    if (!std::isfinite(c(k)))
      return absl::InvalidArgumentError(absl::StrCat(what, ": concept '", names[k], "' is not a finite number"));
  for (int k = 0; k < m; ++k)
    if (!std::isfinite(c(k)))
      return absl::InvalidArgumentError(absl::StrCat(what, ": concept '", names[k], "' is not finite"));
  return c;
}

v1::ConceptVector ToVector(const Eigen::VectorXd& c, const pipeline::ConceptTreePolicy& p) {
  v1::ConceptVector v;
  for (int k = 0; k < c.size(); ++k) {
    v.add_values(c(k));
    v.add_names(p.concept_names()[k]);
  }
  v.set_task(p.model().concept_set().task());
  v.set_concept_set_version(p.model().concept_set().version());
  return v;
}

v1::Branch ToBranch(tree::Branch b) { return b == tree::Branch::kLeft ? v1::BRANCH_LEFT : v1::BRANCH_RIGHT; }

}  // namespace

v1::DecisionPath ToPathProto(const pipeline::PolicyDecision& pd) {
  v1::DecisionPath path;
  for (const auto& s : pd.steps) {
    auto* ps = path.add_steps();
    ps->set_node(s.step.node);
    ps->set_feature(s.step.feature);
    ps->set_concept_name(s.concept_name);
    ps->set_copy(s.is_history ? v1::CONCEPT_COPY_HISTORY : v1::CONCEPT_COPY_CURRENT);
    ps->set_threshold(s.step.threshold);
    ps->set_value(s.step.value);
    ps->set_branch(ToBranch(s.step.branch));
  }
  path.set_leaf(pd.path.leaf);
  return path;
}

void FillDecision(const pipeline::PolicyDecision& pd, const pipeline::ConceptTreePolicy& p, v1::Decision* out) {
  *out->mutable_path() = ToPathProto(pd);
  out->set_skill(pd.skill);
  out->clear_leaf_distribution();
  for (int k = 0; k < static_cast<int>(pd.leaf_distribution.size()); ++k) {
    auto* sp = out->add_leaf_distribution();
    sp->set_skill(p.tree().classes[k]);
    sp->set_probability(pd.leaf_distribution[k]);
  }
  out->set_min_margin(pd.steps.empty() ? 0.0 : pd.path.min_margin);
  out->set_path_confidence(model::PathConfidence(out->path()));
}

absl::StatusOr<std::shared_ptr<const PolicyModel>> PolicyEngine::Build(const v1::GetModelResponse& m) {
  auto pm = std::make_shared<PolicyModel>();
  pm->version = m.info().model_version();
  pm->task = m.info().task().empty() ? m.model().concept_set().task() : m.info().task();
  ASSIGN_OR_RETURN(pm->policy, pipeline::ConceptTreePolicy::Load(m.model()));
  return std::shared_ptr<const PolicyModel>(std::move(pm));
}

absl::StatusOr<v1::Decision> PolicyEngine::Predict(const v1::PredictRequest& req, v1::DecisionTimings* timings) {
  v1::DecisionTimings local;
  v1::DecisionTimings& t = timings != nullptr ? *timings : local;
  if (req.task().empty()) return absl::InvalidArgumentError("task is required");
  const bool has_concepts = req.concepts().values_size() > 0;
  const bool has_frame = !req.frame().image().empty() || req.frame().frame_id() > 0;
  if (has_concepts == has_frame)
    return absl::InvalidArgumentError("give exactly one of concepts or frame (image bytes or a stored frame_id)");
  ASSIGN_OR_RETURN(auto model, Model(req.task(), ""));
  const auto& p = model->policy;

  v1::ConceptVector cv;
  if (has_concepts) {
    cv = req.concepts();
  } else {
    if (!backend_.infer) return absl::FailedPreconditionError("no concept service configured");
    const auto asked = std::chrono::steady_clock::now();
    ASSIGN_OR_RETURN(v1::InferResponse inferred, backend_.infer(req.frame(), req.task(), model->version));
    t = inferred.timings();
    t.set_concept_ms(util::MillisecondsSince(asked));
    cv = std::move(*inferred.mutable_concepts());
  }
  ASSIGN_OR_RETURN(Eigen::VectorXd c, AlignConcepts(cv, p, "concepts"));

  std::optional<Eigen::VectorXd> prev;
  if (req.previous_concepts().values_size() > 0) {
    ASSIGN_OR_RETURN(prev, AlignConcepts(req.previous_concepts(), p, "previous_concepts"));
  } else if (!req.episode_id().empty() && p.history()) {
    std::lock_guard<std::mutex> lock(mu_);
    auto it = history_.find(req.episode_id());
    // History from another model version has another concept layer: not comparable.
    if (it != history_.end() && it->second.model_version == model->version) prev = it->second.previous;
  }
  const auto tree_began = std::chrono::steady_clock::now();
  ASSIGN_OR_RETURN(pipeline::PolicyDecision pd, p.Decide(c, prev ? &*prev : nullptr));
  t.set_tree_ms(util::MillisecondsSince(tree_began));

  v1::Decision d;
  d.set_decision_id(util::NewUuid());
  d.set_model_version(model->version);
  d.set_episode_id(req.episode_id());
  d.set_robot_id(req.robot_id().empty() ? req.frame().robot_id() : req.robot_id());
  d.set_frame_id(req.frame().frame_id());
  if (!req.frame().image().empty()) {  // a camera frame: the store links it when ingest stores it
    d.set_camera_id(req.frame().camera_id().empty() ? "side" : req.frame().camera_id());
    d.set_frame_sequence(req.frame().sequence());
  }
  d.set_step(req.step());
  *d.mutable_concepts() = ToVector(c, p);
  if (p.history()) *d.mutable_previous_concepts() = ToVector(prev ? *prev : c, p);
  FillDecision(pd, p, &d);
  *d.mutable_time() = NowTimestamp();
  d.set_expected_skill(req.expected_skill());
  if (!req.dry_run()) {
    if (!backend_.put_decision) return absl::FailedPreconditionError("no store configured");
    const auto store_began = std::chrono::steady_clock::now();
    RETURN_IF_ERROR(backend_.put_decision(d));
    t.set_store_ms(util::MillisecondsSince(store_began));
  }
  // A dry run ("what would it do?") leaves the episode as it was: no stored decision, no
  // history step.
  if (!req.episode_id().empty() && !req.dry_run()) {
    std::lock_guard<std::mutex> lock(mu_);
    auto [it, inserted] = history_.insert_or_assign(req.episode_id(), EpisodeHistory{model->version, c});
    if (inserted) {
      history_order_.push_back(req.episode_id());
      // Bounded memory: the oldest episodes' histories go first (an episode that comes back
      // after that starts again with c_{t-1} = c_t, as at its first step).
      while (history_order_.size() > kMaxEpisodeHistories) {
        history_.erase(history_order_.front());
        history_order_.pop_front();
      }
    }
  }
  return d;
}

absl::StatusOr<v1::Decision> PolicyEngine::Explain(const std::string& id) {
  if (id.empty()) return absl::InvalidArgumentError("decision_id is required");
  return backend_.get_decision(id);
}

absl::StatusOr<std::vector<double>> PolicyEngine::DecisionInput(const PolicyModel& m, const v1::Decision& d) const {
  ASSIGN_OR_RETURN(Eigen::VectorXd c, AlignConcepts(d.concepts(), m.policy, "stored concepts"));
  std::vector<double> cur(c.data(), c.data() + c.size());
  if (!m.policy.history()) return cur;
  std::vector<double> input;
  if (d.previous_concepts().values_size() > 0) {
    ASSIGN_OR_RETURN(Eigen::VectorXd pc, AlignConcepts(d.previous_concepts(), m.policy, "stored previous concepts"));
    input.assign(pc.data(), pc.data() + pc.size());
  } else {
    input = cur;
  }
  input.insert(input.end(), cur.begin(), cur.end());
  return input;
}

absl::StatusOr<v1::Intervention> PolicyEngine::Intervene(const v1::InterveneRequest& req) {
  if (req.edits_size() == 0) return absl::InvalidArgumentError("give at least one concept edit");
  ASSIGN_OR_RETURN(v1::Decision d, Explain(req.decision_id()));
  ASSIGN_OR_RETURN(auto model, Model("", d.model_version()));
  ASSIGN_OR_RETURN(std::vector<double> input, DecisionInput(*model, d));
  for (const auto& e : req.edits()) {
    const bool hist = e.copy() == v1::CONCEPT_COPY_HISTORY;
    const int f = model->policy.FeatureIndex(e.concept_name(), hist);
    if (f < 0)
      return absl::InvalidArgumentError(absl::StrCat("unknown concept '", e.concept_name(), "'",
                                                     hist && !model->policy.history()
                                                         ? " history copy (the model has no history)"
                                                         : ""));
    if (!std::isfinite(e.value()))
      return absl::InvalidArgumentError(absl::StrCat("edit of '", e.concept_name(), "' is not finite"));
    input[f] = e.value();
  }
  const pipeline::PolicyDecision pd = model->policy.DecideOnInput(input);
  v1::Intervention iv;
  iv.set_intervention_id(util::NewUuid());
  iv.set_decision_id(d.decision_id());
  *iv.mutable_edits() = req.edits();
  *iv.mutable_new_path() = ToPathProto(pd);
  iv.set_new_skill(pd.skill);
  iv.set_operator_id(req.operator_id());
  *iv.mutable_time() = NowTimestamp();
  RETURN_IF_ERROR(backend_.put_intervention(iv));
  return iv;
}

// A tree edit as the operator sends it (`ctree intervene --set`): concept name and copy.
v1::ConceptEdit PolicyEngine::EditProto(const pipeline::ConceptTreePolicy& p, const tree::ConceptEdit& e,
                                        double before) {
  const tree::ConceptRef ref =
      tree::ResolveFeature(e.feature, static_cast<int>(p.concept_names().size()), p.history());
  v1::ConceptEdit edit;
  edit.set_concept_name(p.concept_names()[ref.concept_index]);
  edit.set_copy(ref.is_history ? v1::CONCEPT_COPY_HISTORY : v1::CONCEPT_COPY_CURRENT);
  edit.set_value(e.value);
  edit.set_before(before);
  return edit;
}

absl::StatusOr<v1::DiagnoseResponse> PolicyEngine::Diagnose(const v1::DiagnoseRequest& req) {
  ASSIGN_OR_RETURN(v1::Decision d, Explain(req.decision_id()));
  const std::string expected = req.expected_skill().empty() ? d.expected_skill() : req.expected_skill();
  if (expected.empty()) return absl::InvalidArgumentError("expected_skill is required (the decision has none recorded)");
  ASSIGN_OR_RETURN(auto model, Model("", d.model_version()));
  ASSIGN_OR_RETURN(std::vector<double> input, DecisionInput(*model, d));
  const auto& p = model->policy;
  ASSIGN_OR_RETURN(tree::Diagnosis dg, tree::Diagnose(p.tree(), input, expected, p.history(),
                                                      static_cast<int>(p.concept_names().size())));
  std::vector<double> edited = input;
  for (const tree::ConceptEdit& e : dg.edits) edited[e.feature] = e.value;
  const pipeline::PolicyDecision after = p.DecideOnInput(edited);
  v1::DiagnoseResponse out;
  out.set_decision_id(d.decision_id());
  out.set_predicted_skill(p.tree().classes[dg.error_path.predicted_class]);
  out.set_expected_skill(expected);
  out.set_divergent_node(dg.divergent_node);
  out.set_concept_name(p.concept_names()[dg.concept_ref.concept_index]);
  out.set_copy(dg.concept_ref.is_history ? v1::CONCEPT_COPY_HISTORY : v1::CONCEPT_COPY_CURRENT);
  out.set_threshold(dg.threshold);
  out.set_value(dg.value);
  out.set_taken(ToBranch(dg.taken));
  out.set_required(ToBranch(dg.required));
  out.set_shared_prefix(dg.shared_prefix);
  out.set_target_leaf(dg.target_leaf);
  out.set_suggested_value(dg.suggested_value);
  out.set_skill_after_edit(after.skill);
  if (std::isfinite(dg.lower)) out.set_lower_bound(dg.lower);
  if (std::isfinite(dg.upper)) out.set_upper_bound(dg.upper);
  for (const tree::ConceptEdit& e : dg.edits) *out.add_edits() = EditProto(p, e, input[e.feature]);
  out.set_single_edit(dg.single_edit);
  return out;
}

absl::StatusOr<v1::CounterfactualResponse> PolicyEngine::Counterfactual(const v1::CounterfactualRequest& req) {
  if (req.skill().empty()) return absl::InvalidArgumentError("skill is required");
  ASSIGN_OR_RETURN(v1::Decision d, Explain(req.decision_id()));
  ASSIGN_OR_RETURN(auto model, Model("", d.model_version()));
  ASSIGN_OR_RETURN(std::vector<double> input, DecisionInput(*model, d));
  const auto& p = model->policy;
  absl::StatusOr<tree::Counterfactual> cf = tree::FindCounterfactual(p.tree(), input, req.skill());
  if (absl::IsInvalidArgument(cf.status()) && p.tree().ClassIndex(req.skill()) < 0)
    return absl::InvalidArgumentError(absl::StrCat("skill '", req.skill(), "' is not in the skill library of model ",
                                                   d.model_version()));
  RETURN_IF_ERROR(cf.status());
  std::vector<double> edited = input;
  for (const tree::ConceptEdit& e : cf->edits) edited[e.feature] = e.value;
  const pipeline::PolicyDecision after = p.DecideOnInput(edited);
  if (after.skill != req.skill())  // the search is exact; a mismatch is a bug, not an answer
    return absl::InternalError(absl::StrCat("counterfactual for ", d.decision_id(), " reaches ", after.skill,
                                            ", not ", req.skill()));
  v1::CounterfactualResponse out;
  out.set_predicted_skill(d.skill());
  v1::Counterfactual& c = *out.mutable_counterfactual();
  c.set_decision_id(d.decision_id());
  c.set_skill(req.skill());
  for (size_t i = 0; i < cf->edits.size(); ++i) *c.add_edits() = EditProto(p, cf->edits[i], cf->before[i]);
  c.set_total_change(cf->total_change);
  *c.mutable_path() = ToPathProto(after);
  c.set_model_version(d.model_version());
  return out;
}

absl::StatusOr<v1::ExportResponse> PolicyEngine::Export(const v1::ExportRequest& req) {
  ASSIGN_OR_RETURN(auto model, Model(req.task(), req.model_version()));
  v1::ExportResponse r;
  r.set_model_version(model->version);
  switch (req.format()) {
    case v1::EXPORT_FORMAT_DOT:
      r.set_text(tree::ExportDot(model->policy.tree()));
      break;
    case v1::EXPORT_FORMAT_JSON:
      r.set_text(tree::ExportJson(model->policy.tree()));
      break;
    default:
      r.set_text(tree::ExportText(model->policy.tree()));
  }
  return r;
}

void PolicyEngine::ResetEpisode(const std::string& episode_id) {
  std::lock_guard<std::mutex> lock(mu_);
  if (history_.erase(episode_id) > 0)
    history_order_.erase(std::find(history_order_.begin(), history_order_.end(), episode_id));
}

size_t PolicyEngine::episode_histories() const {
  std::lock_guard<std::mutex> lock(mu_);
  return history_.size();
}

}  // namespace concepttree::services
