// results.json of an experiment: every figure of report.md, machine-readable, one section per
// function.
#include <string>

#include <nlohmann/json.hpp>

#include "common/experiment/experiment.h"
#include "common/experiment/paper.h"
#include "common/experiment/report_format.h"
#include "common/sim/variation.h"

namespace concepttree::experiment {
namespace {

using namespace report;  // NOLINT: the shared formatting helpers

// The run's options and provenance.
json ExperimentJson(const ExperimentResults& r) {
  const ExperimentOptions& o = r.options;
  json cfg = {{"preset", o.preset},
              {"quick", o.quick},
              {"tasks", o.tasks},
              {"seeds", o.seeds},
              {"train_episodes", o.data.train_episodes},
              {"test_episodes_override", o.data.test_episodes},
              {"frame_stride", o.data.frame_stride},
              {"window_frames", o.data.window_frames},
              {"augment_copies", o.data.augment_copies},
              {"concept_steps", o.concept_steps},
              {"concept_layer_inputs",
               o.condition_inputs ? json{{"standardize", o.input.standardize}, {"max_dim", o.input.max_dim}}
                                  : json("raw")},
              {"weight_decay", o.weight_decay},
              {"label_smoothing", o.label_smoothing},
              {"decision_concepts", !o.held_out_decision_concepts ? "in-sample"
                                    : o.choose_decision_concepts ? "choose"
                                                                 : "held-out"},
              {"main_depth", o.main_depth},
              {"depths", o.depths},
              {"lambdas", o.lambdas},
              {"lambda_depths", {o.lambda_depth_min, o.lambda_depth_max}},
              {"linear_path_points", o.linear_path_points},
              {"linear_max_rows", o.linear_max_rows},
              {"encoder", {{"id", r.encoder_id}, {"version", r.encoder_version}}},
              {"episodes_shared_across_seeds", true},
              {"train_sim_seeds_from", o.data.train_seed_base},
              {"test_sim_seeds_from", o.data.test_seed_base},
              {"test_split", std::string(sim::SplitName(o.data.test_split))},
              {"data", "simulated (ct_sim): frames, VLM labels (sim-vlm-v1), similarity scores (sim-clip-v1)"},
              {"command", o.command_line},
              {"wall_seconds", r.wall_seconds},
              {"cr_unit", "fraction in [0, 1]; paper_* values converted from the paper's percent"}};
  return cfg;
}

// One entry per task: its shape, data and timings.
json TasksJson(const ExperimentResults& r) {
  json tasks = json::array();
  for (const auto& t : r.tasks)
    tasks.push_back({{"id", t.id},
                     {"name", t.name},
                     {"concepts", t.concepts},
                     {"skills", t.classes},
                     {"steps", t.num_steps},
                     {"lambda", t.lambda},
                     {"train_episodes", t.train_episodes},
                     {"train_frames", t.train_frames},
                     {"frames_per_window", t.frames_per_window},
                     {"window_drift", t.window_drift},
                     {"vlm_label_error", t.label_error},
                     {"concept_input_dim", t.concept_input_dim},
                     {"feature_cache", {{"hits", t.feature_cache_hits}, {"misses", t.feature_cache_misses}}},
                     {"test_episodes", t.test_episodes},
                     {"test_steps", t.test_steps},
                     {"data_seconds", t.data_seconds},
                     {"render_seconds", t.render_seconds},
                     {"encode_seconds", t.encode_seconds},
                     {"method_seconds", t.method_seconds}});
  return tasks;
}

// The CR table: one row per task, method and history setting, with the paper's value.
json MethodRowsJson(const ExperimentResults& r) {
  json rows = json::array();
  for (const auto& m : r.methods) {
    auto cr = MS(m.cr);
    auto sa = MS(m.step_accuracy);
    json row = {{"task", m.task},
                {"method", m.method},
                {"history", m.history},
                {"cr_mean", cr ? json(cr->mean) : json(nullptr)},
                {"cr_std", cr ? json(cr->std) : json(nullptr)},
                {"seeds", static_cast<int>(m.cr.size())},
                {"step_accuracy", sa ? json(sa->mean) : json(nullptr)},
                {"step_accuracy_std", sa ? json(sa->std) : json(nullptr)},
                {"cr_per_seed", SeedsJson(m.cr)}};
    if (!m.held_out_concepts.empty()) row["tree_on_held_out_concepts_per_seed"] = SeedsJson(m.held_out_concepts);
    if (!m.lambda.empty()) {
      row["linear_lambda_per_seed"] = SeedsJson(m.lambda);
      row["linear_nonzero_weights_per_seed"] = SeedsJson(m.nonzero_weights);
    }
    if (auto p = PaperMainResult(PaperMethodName(m.method), m.history, m.task)) {
      row["paper_cr_mean"] = p->mean / 100;
      row["paper_cr_std"] = p->std / 100;
    }
    rows.push_back(row);
  }
  return rows;
}

// Settings, depth and λ sweeps.
json AblationsJson(const ExperimentResults& r) {
  json ab;
  json settings = json::array();
  for (const auto& s : r.settings)
    settings.push_back({{"task", s.task},
                        {"setting", s.setting},
                        {"cr", MSJson(s.cr)},
                        {"used_concepts", MSJson(s.used_concepts)},
                        {"internal_nodes", MSJson(s.internal_nodes)},
                        {"leaves", MSJson(s.leaves)},
                        {"path_length", MSJson(s.path_length)},
                        {"cr_per_seed", SeedsJson(s.cr)}});
  ab["settings"] = settings;
  json depth = json::array();
  for (const auto& p : r.depth)
    depth.push_back({{"task", p.task},
                     {"history", p.history},
                     {"depth", p.depth},
                     {"cr", MSJson(p.cr)},
                     {"step_accuracy", MSJson(p.step_accuracy)},
                     {"used_concepts", MSJson(p.used_concepts)},
                     {"internal_nodes", MSJson(p.internal_nodes)},
                     {"leaves", MSJson(p.leaves)},
                     {"path_length", MSJson(p.path_length)}});
  ab["depth"] = depth;
  json lam = json::array();
  for (const auto& p : r.lambda)
    lam.push_back({{"task", p.task}, {"lambda", p.lambda}, {"depth", p.depth}, {"cr", MSJson(p.cr)}});
  ab["lambda"] = lam;
  json best = json::array();
  for (const auto& t : r.tasks)
    for (const LambdaBest& b : BestDepths(r, t.id)) {
      json e = {{"task", t.id},
                {"lambda", b.lambda},
                {"best_depth", b.depth},
                {"cr", {{"mean", b.cr.mean}, {"std", b.cr.std}}}};
      if (auto p = PaperSkillLossResult(b.lambda, t.id))
        e["paper"] = {{"cr_mean", p->mean / 100}, {"cr_std", p->std / 100}, {"best_depth", p->depth}};
      best.push_back(e);
    }
  ab["lambda_best_depth"] = best;
  return ab;
}

// Tree against linear head, concept importance, concept-layer accuracy.
json InterpretabilityJson(const ExperimentResults& r) {
  json interp;
  json tvl = json::array();
  for (const auto& x : r.interpretability) {
    json e = {{"task", x.task},
              {"history", x.history},
              {"tree", {{"uc", MSJson(x.tree_uc)}, {"in", MSJson(x.tree_in)}, {"apl", MSJson(x.tree_apl)}}},
              {"linear", {{"uc", MSJson(x.linear_uc)}, {"nzw", MSJson(x.linear_nzw)}, {"cps", MSJson(x.linear_cps)}}}};
    if (auto p = PaperInterpretabilityFor(x.task); p && x.history) {
      auto pv = [](const PaperValue& v) { return json{{"mean", v.mean}, {"std", v.std}}; };
      e["paper"] = {{"tree", {{"uc", pv(p->tree_uc)}, {"in", pv(p->tree_in)}, {"apl", pv(p->tree_apl)}}},
                    {"linear", {{"uc", pv(p->linear_uc)}, {"nzw", pv(p->linear_nzw)}, {"cps", pv(p->linear_cps)}}}};
    }
    tvl.push_back(e);
  }
  interp["tree_vs_linear"] = tvl;
  json imp = json::array();
  for (const auto& x : r.importance) {
    const TaskInfo* t = FindTask(r, x.task);
    json cs = json::array();
    for (size_t k = 0; k < x.tree_importance.size(); ++k)
      cs.push_back({{"concept", t ? t->concepts[k] : std::to_string(k)},
                    {"importance", MSJson(x.tree_importance[k])},
                    {"linear_abs_weight", MSJson(x.linear_weight[k])}});
    imp.push_back({{"task", x.task}, {"history", x.history}, {"concepts", cs}});
  }
  interp["concept_importance"] = imp;
  json cacc = json::array();
  for (const auto& x : r.concept_accuracy) {
    const TaskInfo* t = FindTask(r, x.task);
    json cs = json::array();
    for (size_t k = 0; k < x.test_accuracy.size(); ++k)
      cs.push_back({{"concept", t ? t->concepts[k] : std::to_string(k)},
                    {"test_accuracy_vs_truth", MSJson(x.test_accuracy[k])},
                    {"test_true_fraction", x.test_true_fraction[k]},
                    {"train_accuracy_vs_vlm_label", MSJson(x.train_label_accuracy[k])},
                    {"test_brier", MSJson(x.test_brier[k])},
                    {"path_uses", x.path_uses[k]},
                    {"path_wrong", x.path_wrong[k]}});
    cacc.push_back({{"task", x.task}, {"concepts", cs}});
  }
  interp["concept_layer_accuracy"] = cacc;
  return interp;
}

// The intervention study per task, totals and cases.
json InterventionsJson(const ExperimentResults& r) {
  json iv;
  json per = json::array();
  int te = 0, tf = 0, td = 0, ta = 0;
  json cases = json::array();
  for (const auto& x : r.interventions) {
    per.push_back({{"task", x.task},
                   {"history", x.history},
                   {"errors", x.errors},
                   {"diagnosed", x.diagnosed},
                   {"fixed", x.fixed},
                   {"edit_agrees_with_truth", x.truth_agrees},
                   {"single_edit", x.single_edit},
                   {"counterfactuals", x.counterfactuals},
                   {"mean_counterfactual_edits", x.counterfactuals > 0 ? json(static_cast<double>(x.counterfactual_edits) /
                                                                              x.counterfactuals)
                                                                       : json(nullptr)},
                   {"fix_rate", x.errors > 0 ? json(static_cast<double>(x.fixed) / x.errors) : json(nullptr)},
                   {"fix_rate_over_seeds", MSJson(x.fix_rate)}});
    te += x.errors;
    tf += x.fixed;
    td += x.diagnosed;
    ta += x.truth_agrees;
    for (const auto& [seed, c] : x.cases)
      cases.push_back({{"task", x.task},
                       {"history", x.history},
                       {"seed", seed},
                       {"episode", c.episode},
                       {"step", c.step},
                       {"expected", c.expected},
                       {"predicted", c.predicted},
                       {"diagnosed", c.diagnosed},
                       {"concept", c.concept_name},
                       {"history_copy", c.is_history},
                       {"value", c.value},
                       {"threshold", c.threshold},
                       {"suggested", c.suggested},
                       {"edits", c.edits},
                       {"counterfactual_edits", c.counterfactual_edits},
                       {"after", c.after},
                       {"fixed", c.fixed},
                       {"truth", c.truth},
                       {"edit_agrees_with_truth", c.truth_agrees}});
  }
  iv["per_task"] = per;
  iv["total"] = {{"errors", te},
                 {"diagnosed", td},
                 {"fixed", tf},
                 {"edit_agrees_with_truth", ta},
                 {"fix_rate", te > 0 ? json(static_cast<double>(tf) / te) : json(nullptr)}};
  iv["cases"] = cases;
  return iv;
}

// Oracle perception: the tree on the true test concepts.
json DiagnosticsJson(const ExperimentResults& r) {
  json diag = json::array();
  for (const auto& m : r.oracle) {
    auto cr = MS(m.cr);
    auto sa = MS(m.step_accuracy);
    diag.push_back({{"task", m.task},
                    {"method", m.method},
                    {"history", m.history},
                    {"cr_mean", cr ? json(cr->mean) : json(nullptr)},
                    {"cr_std", cr ? json(cr->std) : json(nullptr)},
                    {"step_accuracy", sa ? json(sa->mean) : json(nullptr)}});
  }
  return {{"oracle_perception", diag},
          {"note", "tree (main depth) fit on the VLM labels of the training frames, evaluated on the "
                               "ground-truth concepts of the test decision frames: ConceptTree with perfect "
                               "perception (not in the paper)"}};
}

}  // namespace

std::string ResultsJson(const ExperimentResults& r) {
  json j;
  j["experiment"] = ExperimentJson(r);
  j["tasks"] = TasksJson(r);
  j["rows"] = MethodRowsJson(r);
  json vlm = json::array();
  for (const VlmPolicyRun& v : r.vlm_policy)
    vlm.push_back({{"task", v.task}, {"history", v.history}, {"model", v.model}, {"endpoint", r.options.vlm_policy.endpoint},
                   {"cr", v.cr}, {"step_accuracy", v.step_accuracy}, {"decisions", v.decisions},
                   {"unanswered", v.unanswered}, {"requests", v.requests}, {"prompt_tokens", v.prompt_tokens},
                   {"completion_tokens", v.completion_tokens}, {"first_failure", v.first_failure}});
  j["vlm_policy"] = vlm;
  j["ablations"] = AblationsJson(r);
  j["interpretability"] = InterpretabilityJson(r);
  j["interventions"] = InterventionsJson(r);
  j["gating"] = GatingJson(r);
  j["diagnostics"] = DiagnosticsJson(r);
  return j.dump(1);
}

}  // namespace concepttree::experiment
