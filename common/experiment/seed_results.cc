#include "common/experiment/seed_results.h"

#include <cmath>

namespace concepttree::experiment::internal {
namespace {
// Copies seed s's value of `from` into `to` (a part holds only its own seed's values).
void PutFrom(PerSeed& to, const PerSeed& from, int s) {
  if (s < static_cast<int>(from.size()) && !std::isnan(from[s])) Put(to, s, from[s]);
}

void FileMethods(const std::vector<MethodResult>& from, int s, std::vector<MethodResult>* to) {
  for (const MethodResult& x : from) {
    MethodResult& r = FindOrAdd(*to, MethodResult{.task = x.task, .method = x.method, .history = x.history});
    PutFrom(r.cr, x.cr, s), PutFrom(r.step_accuracy, x.step_accuracy, s);
    PutFrom(r.lambda, x.lambda, s), PutFrom(r.nonzero_weights, x.nonzero_weights, s);
    PutFrom(r.held_out_concepts, x.held_out_concepts, s);
  }
}

}  // namespace

void Put(PerSeed& v, int seed, double x) {
  if (static_cast<int>(v.size()) <= seed) v.resize(seed + 1, std::nan(""));
  v[seed] = x;
}

// Files one seed's part of the results into `res`, in the order the part created its entries.
void FileSeed(const ExperimentResults& part, int s, ExperimentResults* res) {
  FileMethods(part.methods, s, &res->methods);
  FileMethods(part.oracle, s, &res->oracle);
  for (const DepthPoint& x : part.depth) {
    DepthPoint& p = FindOrAdd(res->depth, DepthPoint{.task = x.task, .history = x.history, .depth = x.depth});
    PutFrom(p.cr, x.cr, s), PutFrom(p.step_accuracy, x.step_accuracy, s);
    PutFrom(p.used_concepts, x.used_concepts, s), PutFrom(p.internal_nodes, x.internal_nodes, s);
    PutFrom(p.leaves, x.leaves, s), PutFrom(p.path_length, x.path_length, s);
  }
  for (const LambdaPoint& x : part.lambda) {
    LambdaPoint& p = FindOrAdd(res->lambda, LambdaPoint{.task = x.task, .lambda = x.lambda, .depth = x.depth});
    PutFrom(p.cr, x.cr, s);
  }
  for (const SettingResult& x : part.settings) {
    SettingResult& r = FindOrAdd(res->settings, SettingResult{.task = x.task, .setting = x.setting});
    PutFrom(r.cr, x.cr, s), PutFrom(r.used_concepts, x.used_concepts, s);
    PutFrom(r.internal_nodes, x.internal_nodes, s), PutFrom(r.leaves, x.leaves, s);
    PutFrom(r.path_length, x.path_length, s);
  }
  for (const InterpretabilityResult& x : part.interpretability) {
    InterpretabilityResult& r = FindOrAdd(res->interpretability, InterpretabilityResult{.task = x.task, .history = x.history});
    PutFrom(r.tree_uc, x.tree_uc, s), PutFrom(r.tree_in, x.tree_in, s), PutFrom(r.tree_apl, x.tree_apl, s);
    PutFrom(r.linear_uc, x.linear_uc, s), PutFrom(r.linear_nzw, x.linear_nzw, s);
    PutFrom(r.linear_cps, x.linear_cps, s);
  }
  for (const ImportanceResult& x : part.importance) {
    ImportanceResult& r = FindOrAdd(res->importance, ImportanceResult{.task = x.task, .history = x.history, .tree_importance = std::vector<PerSeed>(x.tree_importance.size()), .linear_weight = std::vector<PerSeed>(x.linear_weight.size())});
    for (size_t k = 0; k < x.tree_importance.size(); ++k) PutFrom(r.tree_importance[k], x.tree_importance[k], s);
    for (size_t k = 0; k < x.linear_weight.size(); ++k) PutFrom(r.linear_weight[k], x.linear_weight[k], s);
  }
  for (const InterventionResult& x : part.interventions) {
    InterventionResult& r = FindOrAdd(res->interventions, InterventionResult{.task = x.task, .history = x.history});
    r.errors += x.errors, r.diagnosed += x.diagnosed, r.fixed += x.fixed, r.truth_agrees += x.truth_agrees;
    r.single_edit += x.single_edit;
    r.counterfactuals += x.counterfactuals, r.counterfactual_edits += x.counterfactual_edits;
    r.fix_rate.insert(r.fix_rate.end(), x.fix_rate.begin(), x.fix_rate.end());
    r.cases.insert(r.cases.end(), x.cases.begin(), x.cases.end());
  }
  for (const GatingResult& x : part.gating) {
    GatingResult& r = FindOrAdd(res->gating, GatingResult{.task = x.task, .history = x.history});
    r.decisions.insert(r.decisions.end(), x.decisions.begin(), x.decisions.end());
  }
  for (const auto& [task, tree] : part.trees) res->trees.emplace(task, tree);
}

void FileSeedAccuracy(const ConceptAccuracyResult& part, int s, ConceptAccuracyResult* acc) {
  for (size_t k = 0; k < part.test_accuracy.size(); ++k) {
    PutFrom(acc->test_accuracy[k], part.test_accuracy[k], s);
    PutFrom(acc->train_label_accuracy[k], part.train_label_accuracy[k], s);
    PutFrom(acc->test_brier[k], part.test_brier[k], s);
    acc->path_uses[k] += part.path_uses[k];
    acc->path_wrong[k] += part.path_wrong[k];
  }
  PutFrom(acc->path_accuracy, part.path_accuracy, s);
  PutFrom(acc->path_margin, part.path_margin, s);
}

// How true the concept values on the test decision paths are (ConceptAccuracyResult).
void PathConceptStats(const TaskData& d, const TreeRun& t, int seed, ConceptAccuracyResult* acc) {
  const int m = d.num_concepts();
  int64_t n = 0, right = 0;
  double margin = 0;
  for (const TestEpisode& ep : d.test)
    for (size_t k = 0; k < ep.steps.size(); ++k) {
      const TestStep& st = ep.steps[k];
      const TestStep& before = k == 0 ? st : ep.steps[k - 1];
      for (const tree::PathStep& p : t.paths[st.row].steps) {
        const bool prev = t.history && p.feature < m;
        const int c = t.history ? p.feature % m : p.feature;
        const double v = t.inputs[st.row][p.feature];
        const bool ok = (v > 0.5) == ((prev ? before : st).truth[c] == 1);
        ++n;
        right += ok;
        margin += std::abs(v - 0.5);
        ++acc->path_uses[c];
        acc->path_wrong[c] += !ok;
      }
    }
  Put(acc->path_accuracy, seed, n ? static_cast<double>(right) / n : std::nan(""));
  Put(acc->path_margin, seed, n ? margin / n : std::nan(""));
}


}  // namespace concepttree::experiment::internal
