// report.md of an experiment (one section per function) and WriteOutputs (which also writes
// results.json, draws the plots and renders the trees).
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <map>
#include <optional>
#include <set>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "common/experiment/experiment.h"
#include "common/experiment/paper.h"
#include "common/experiment/report_format.h"
#include "common/metrics/episode_metrics.h"
#include "common/sim/variation.h"
#include "common/tree/export.h"
#include "common/util/csv.h"
#include "common/util/status_macros.h"

namespace concepttree::experiment {
namespace {

using namespace report;  // NOLINT: the shared formatting helpers

// The header and separator rows of a table with a column per task after "| | Method |".
std::pair<std::string, std::string> TaskColumns(const ExperimentResults& r) {
  std::string head = "| | Method |";
  std::string sep = "|---|---|";
  for (const auto& t : r.tasks) {
    absl::StrAppend(&head, " ", t.name, " |");
    absl::StrAppend(&sep, "---|");
  }
  return {head, sep};
}

// The header, the protocol and the task table.
void ProtocolSection(const ExperimentResults& r, std::string* out) {
  const ExperimentOptions& o = r.options;
  auto add = [out](const std::string& s) { absl::StrAppend(out, s, "\n"); };
  add("# ConceptTree experiments on the simulated kitchen");
  add("");
  add(absl::StrCat("Command: `", o.command_line.empty() ? "(library call)" : o.command_line, "`  "));
  add(absl::StrCat("Preset: **", o.preset, "**, ", o.seeds, " seeds, wall time ",
                   absl::StrFormat("%.1f", r.wall_seconds), " s. Encoder: ", r.encoder_id, " (", r.encoder_version,
                   ")."));
  add("");
  add("Everything here is **simulated**: frames from the simulator (`common/sim`), concept labels from the simulated "
      "VLM annotator, similarity scores from the simulated CLIP-like annotator. The paper's numbers (in parentheses) "
      "come from a real Franka Panda with ResNet-18 features and GPT labels; they are the shape to compare against, "
      "not a target.");
  add("");
  add(absl::StrCat("Protocol: ", o.data.train_episodes,
                   " training episodes per task (simulator train split, seeds from ", o.data.train_seed_base,
                   "), the test episodes below (",
                   o.data.test_split == sim::Split::kTest
                       ? "test split: unseen distractors, placements, lighting"
                       : absl::StrCat("**train split**, held-out seeds from ", o.data.test_seed_base,
                                      ": a diagnostic, not the paper's protocol"),
                   "; seeds from ", o.data.test_seed_base, "), the expert "
                   "skill executed after every decision (a wrong prediction is recorded, the episode goes on); CR = "
                   "longest correct prefix / T, mean over test episodes, then mean ± population std over seeds. The "
                   "episodes are shared by all seeds; seed s sets the concept layer's initialisation and minibatches, "
                   "the tree's random_state and the SAGA shuffling."));
  if (o.data.window_frames < sim::kWindowFrames)
    add(absl::StrCat("\n**Diagnostic run: only the first ", o.data.window_frames,
                     " frames of each 50-frame training window are used** (the paper uses all 50); the test "
                     "decisions are unchanged."));
  add("");
  add(absl::StrCat("Concept layer: ", o.concept_steps, " Adam steps; input ",
                   o.condition_inputs
                       ? absl::StrCat("standardised", o.input.max_dim > 0
                                                          ? absl::StrCat(", projected on at most ", o.input.max_dim,
                                                                         " principal components when wider")
                                                          : "")
                       : "raw features (the paper's layer)",
                   "; weight decay ", o.weight_decay, "; label smoothing ", o.label_smoothing,
                   "; augmented copies per training frame ", o.data.augment_copies,
                   !o.held_out_decision_concepts
                       ? "; decision modules train on the layer's in-sample concept values"
                   : o.choose_decision_concepts
                       ? "; the main ConceptTree's trees train on held-out concept values (each training episode "
                         "read by a layer trained on the others) or on in-sample ones, whichever decides left-out "
                         "training episodes better (per seed; counted in results.json), ConceptSLC's head on the "
                         "held-out ones; the λ sweep and the other ablations on in-sample values"
                       : "; the main ConceptTree's trees and ConceptSLC's head train on held-out concept values "
                         "(each training episode read by a layer trained on the others; the λ sweep and the "
                         "other ablations on in-sample values)",
                   "."));
  add("");
  add("| Task | concepts | skills | steps | training frames (per window) | window drift % | VLM label errors % | "
      "concept-layer input | test episodes | λ | data s | methods s |");
  add("|---|---|---|---|---|---|---|---|---|---|---|---|");
  for (const auto& t : r.tasks)
    add(absl::StrFormat("| %s | %d | %d | %d | %d (%d) | %.1f | %.1f | %d | %d | %g | %.1f | %.1f |", t.name,
                        t.num_concepts, t.num_skills, t.num_steps, t.train_frames, t.frames_per_window,
                        100 * t.window_drift, 100 * t.label_error, t.concept_input_dim, t.test_episodes, t.lambda,
                        t.data_seconds, t.method_seconds));
  add("");
  add("Window drift: the share of the training windows' frames (all 50 of each) whose true concept vector differs "
      "from frame 0's, i.e. where the copied frame-0 label is wrong even if the VLM was right.");
  add("");

}

// §1, the completion-rate table (Table 1 analogue).
void CompletionSection(const ExperimentResults& r, std::string* out) {
  const ExperimentOptions& o = r.options;
  auto add = [out](const std::string& s) { absl::StrAppend(out, s, "\n"); };
  // ---- Table 1.
  add("## 1. Completion rate (Table 1 analogue)");
  add("");
  add(absl::StrCat("CR in %, mean ± std over ", o.seeds, " seeds; the paper's value in parentheses. ConceptTree at max "
                   "depth ", o.main_depth, "."));
  add("");
  const auto [head, sep] = TaskColumns(r);
  add(head);
  add(sep);
  for (bool h : {false, true}) {
    std::string row = absl::StrCat("| ", h ? "w/ H" : "w/o H", " | VLM Policy |");
    for (const auto& t : r.tasks) {
      const MethodResult* x = FindMethod(r, t.id, kVlmPolicy, h);
      absl::StrAppend(&row, " ", x ? Pct(MS(x->cr)) : std::string("not run"), PaperPct(PaperMainResult("VLM Policy", h, t.id)),
                      " |");
    }
    add(row);
    for (const std::string& m : MethodNames()) {
      std::string line = absl::StrCat("| ", h ? "w/ H" : "w/o H", " | ", m, " |");
      for (const auto& t : r.tasks) {
        const MethodResult* x = FindMethod(r, t.id, m, h);
        absl::StrAppend(&line, " ", x ? Pct(MS(x->cr)) : "—", PaperPct(PaperMainResult(PaperMethodName(m), h, t.id)),
                        " |");
      }
      add(line);
    }
  }
  add("");
  add("Step accuracy (% of all test decisions correct, pooled per seed; not in the paper):");
  add("");
  add(head);
  add(sep);
  for (bool h : {false, true})
    for (const std::string& m : MethodNames()) {
      std::string line = absl::StrCat("| ", h ? "w/ H" : "w/o H", " | ", m, " |");
      for (const auto& t : r.tasks) {
        const MethodResult* x = FindMethod(r, t.id, m, h);
        absl::StrAppend(&line, " ", x ? Pct(MS(x->step_accuracy)) : "—", " |");
      }
      add(line);
    }
  add("");
  if (r.vlm_policy.empty()) {
    add("The VLM policy needs a VLM behind an OpenAI-compatible endpoint (`ctree experiment --vlm-policy-endpoint URL "
        "--vlm-policy-model M`); none was given, so it is not run.");
  } else {
    add("VLM policy: asked once per decision (no training seed, so no std); a decision without a valid skill after "
        "the retries counts as wrong.");
    add("");
    add("| Task | History | Model | CR % | step acc. % | decisions | unanswered | requests | tokens (prompt + completion) |");
    add("|---|---|---|---|---|---|---|---|---|");
    for (const VlmPolicyRun& v : r.vlm_policy)
      add(absl::StrFormat("| %s | %s | %s | %.1f | %.1f | %d | %d | %d | %d + %d |", v.task, v.history ? "w/ H" : "w/o H",
                          v.model, 100 * v.cr, 100 * v.step_accuracy, v.decisions, v.unanswered, v.requests,
                          v.prompt_tokens, v.completion_tokens));
  }
  add("");

}

// §2, settings, depth and λ.
void AblationsSection(const ExperimentResults& r, std::string* out) {
  const ExperimentOptions& o = r.options;
  auto add = [out](const std::string& s) { absl::StrAppend(out, s, "\n"); };
  // ---- Ablations.
  add("## 2. Ablations");
  add("");
  add(absl::StrCat("### 2.1 Settings (ConceptTree, max depth ", o.main_depth,
                   ", with history unless noted; the paper's Fig. 'Ablation study' and 'Tree complexity' print no "
                   "numbers)"));
  add("");
  add("| Task | Setting | CR % | UC | leaves | IN | APL |");
  add("|---|---|---|---|---|---|---|");
  for (const auto& t : r.tasks)
    for (const std::string name : {kSettingFull, kSettingNoHistory, kSettingInSampleConcepts, kSettingNoSkillLoss,
                                   kSettingSimilarity, kSettingRawLayer, kSettingConditionedLayer})
      for (const auto& s : r.settings)
        if (s.task == t.id && s.setting == name)
          add(absl::StrCat("| ", t.name, " | ", name, " | ", Pct(MS(s.cr)), " | ", Num(MS(s.used_concepts)), " | ",
                           Num(MS(s.leaves)), " | ", Num(MS(s.internal_nodes)), " | ", Num(MS(s.path_length)), " |"));
  add("");
  add("### 2.2 Maximum depth (CR %, with history / without history)");
  add("");
  add("![depth ablation](depth_ablation.png) ![tree complexity](tree_complexity.png)");
  add("");
  {
    std::string h2 = "| depth |", s2 = "|---|";
    for (const auto& t : r.tasks) {
      absl::StrAppend(&h2, " ", t.name, " w/ H | ", t.name, " w/o H |");
      absl::StrAppend(&s2, "---|---|");
    }
    add(h2);
    add(s2);
    std::set<int> depths;
    for (const auto& p : r.depth) depths.insert(p.depth);
    for (int d : depths) {
      std::string line = absl::StrCat("| ", d, " |");
      for (const auto& t : r.tasks)
        for (bool h : {true, false}) {
          std::string cell = "—";
          for (const auto& p : r.depth)
            if (p.task == t.id && p.history == h && p.depth == d)
              cell = absl::StrCat(Pct(MS(p.cr)), " (APL ", Num(MS(p.path_length), 1), ")");
          absl::StrAppend(&line, " ", cell, " |");
        }
      add(line);
    }
  }
  add("");
  add(absl::StrCat("### 2.3 Skill-loss weight λ (with history; best max depth in [", o.lambda_depth_min, ", ",
                   o.lambda_depth_max, "] per λ, as the paper's App. C; paper in parentheses)"));
  add("");
  {
    std::string h3 = "| λ |", s3 = "|---|";
    for (const auto& t : r.tasks) {
      absl::StrAppend(&h3, " ", t.name, " |");
      absl::StrAppend(&s3, "---|");
    }
    add(h3);
    add(s3);
    for (double l : o.lambdas) {
      std::string line = absl::StrCat("| ", l, " |");
      for (const auto& t : r.tasks) {
        std::string cell = "—";
        for (const LambdaBest& b : BestDepths(r, t.id))
          if (std::abs(b.lambda - l) < 1e-12) {
            cell = absl::StrFormat("%.2f ± %.2f (d=%d)", 100 * b.cr.mean, 100 * b.cr.std, b.depth);
            if (auto p = PaperSkillLossResult(l, t.id))
              absl::StrAppend(&cell, absl::StrFormat(" (%.2f ± %.2f, d=%d)", p->mean, p->std, p->depth));
          }
        absl::StrAppend(&line, " ", cell, " |");
      }
      add(line);
    }
  }
  add("");

}

// §3, tree against linear head, concept importance and accuracy.
// Long by design: three tables of one report section, each a few lines of formatting.
void InterpretabilitySection(const ExperimentResults& r, std::string* out) {
  const ExperimentOptions& o = r.options;
  auto add = [out](const std::string& s) { absl::StrAppend(out, s, "\n"); };
  // ---- Interpretability.
  add("## 3. Interpretability");
  add("");
  add(absl::StrCat("### 3.1 Tree vs. sparse linear model (ConceptTree at depth ", o.main_depth,
                   " vs. ConceptSLC's head on the same concepts; paper's App. G in parentheses, which is with "
                   "history)"));
  add("");
  add("| Task | H | tree UC | tree IN | tree APL | linear UC | linear NZW | linear CPS |");
  add("|---|---|---|---|---|---|---|---|");
  for (const auto& t : r.tasks)
    for (bool h : {true, false})
      for (const auto& x : r.interpretability) {
        if (x.task != t.id || x.history != h) continue;
        std::optional<PaperInterpretability> p;
        if (h) p = PaperInterpretabilityFor(t.id);
        auto cell = [&](const PerSeed& v, const PaperValue* pv, int dec) {
          return absl::StrCat(Num(MS(v), dec), pv ? PaperNum(*pv, dec) : "");
        };
        add(absl::StrCat("| ", t.name, " | ", h ? "yes" : "no", " | ", cell(x.tree_uc, p ? &p->tree_uc : nullptr, 2),
                         " | ", cell(x.tree_in, p ? &p->tree_in : nullptr, 2), " | ",
                         cell(x.tree_apl, p ? &p->tree_apl : nullptr, 2), " | ",
                         cell(x.linear_uc, p ? &p->linear_uc : nullptr, 1), " | ",
                         cell(x.linear_nzw, p ? &p->linear_nzw : nullptr, 1), " | ",
                         cell(x.linear_cps, p ? &p->linear_cps : nullptr, 1), " |"));
      }
  add("");
  add("UC: concepts on the test decision paths (tree; a concept and its history copy count once) or with a nonzero "
      "weight (linear); IN: internal nodes; APL: mean test path length; NZW: nonzero weights; CPS = NZW / skills.");
  add("");
  add("### 3.2 Concept importance on test decision paths (top 5, mean over seeds)");
  add("");
  add("| Task | with history | without history | ConceptSLC Σ|w| (with history) |");
  add("|---|---|---|---|");
  for (const auto& t : r.tasks) {
    std::string cells[3];
    for (const auto& x : r.importance) {
      if (x.task != t.id) continue;
      for (int which = 0; which < (x.history ? 2 : 1); ++which) {
        const std::vector<PerSeed>& v = which == 0 ? x.tree_importance : x.linear_weight;
        std::vector<std::pair<double, int>> ranked;
        for (size_t k = 0; k < v.size(); ++k) {
          auto s = MS(v[k]);
          ranked.emplace_back(s ? s->mean : 0.0, static_cast<int>(k));
        }
        std::stable_sort(ranked.begin(), ranked.end(), [](auto& a, auto& b) { return a.first > b.first; });
        std::vector<std::string> parts;
        for (size_t i = 0; i < std::min<size_t>(5, ranked.size()); ++i)
          parts.push_back(absl::StrFormat("%s %.2f", t.concepts[ranked[i].second], ranked[i].first));
        cells[which == 1 ? 2 : (x.history ? 0 : 1)] = absl::StrJoin(parts, ", ");
      }
    }
    add(absl::StrCat("| ", t.name, " | ", cells[0], " | ", cells[1], " | ", cells[2], " |"));
  }
  add("");
  for (const auto& t : r.tasks)
    add(absl::StrCat("![concept importance ", t.name, "](concept_importance_", t.id, ".png)"));
  add("");
  add("### 3.3 Concept-layer accuracy on the test decision frames (diagnostic, not in the paper)");
  add("");
  add("The ConceptTree concept layer (task λ), thresholded at 0.5, against the simulator's ground truth on the test "
      "decision frames, and against the VLM labels on the training frames.");
  add("");
  add("| Task | concept | test acc. vs truth % | Brier | true on test frames % | train acc. vs VLM label % | "
      "on test paths: uses, wrong side % |");
  add("|---|---|---|---|---|---|---|");
  for (const auto& x : r.concept_accuracy) {
    const TaskInfo* t = FindTask(r, x.task);
    for (size_t k = 0; k < x.test_accuracy.size(); ++k) {
      add(absl::StrFormat("| %s | %s | %s | %s | %.0f | %s | %d, %s |", t ? t->name : x.task,
                          t ? t->concepts[k] : "", Pct(MS(x.test_accuracy[k])), Num(MS(x.test_brier[k]), 3),
                          100 * x.test_true_fraction[k], Pct(MS(x.train_label_accuracy[k])), x.path_uses[k],
                          x.path_uses[k] ? absl::StrFormat("%.1f", 100.0 * x.path_wrong[k] / x.path_uses[k])
                                         : std::string("—")));
    }
  }
  add("");
  add("Concept values on the test decision paths (ConceptTree with history, main depth; a history copy is judged "
      "against the previous decision frame's truth):");
  add("");
  add("| Task | right side of 0.5 % | mean abs(c − 0.5) |");
  add("|---|---|---|");
  for (const auto& x : r.concept_accuracy) {
    const TaskInfo* t = FindTask(r, x.task);
    add(absl::StrFormat("| %s | %s | %s |", t ? t->name : x.task, Pct(MS(x.path_accuracy)),
                        Num(MS(x.path_margin), 3)));
  }
  add("");

}

// §4, the intervention study and a decision-path case.
void InterventionsSection(const ExperimentResults& r, std::string* out) {
  auto add = [out](const std::string& s) { absl::StrAppend(out, s, "\n"); };
  // ---- Interventions.
  add("## 4. Intervention study");
  add("");
  add("Every wrong ConceptTree test decision (main setting, all seeds): the correct-skill leaf with the longest shared "
      "prefix gives the divergent node (App. F); its concept is set to the suggested value — inside the interval every "
      "node of that leaf's path allows it (0 or 1 where the interval holds one) — and any other concept that path "
      "needs on its other side is edited too; then the tree is re-run. \"One concept suffices\": the divergent "
      "concept's edit alone reaches the leaf. \"Fixed\": the edited input reaches the expected skill (all diagnosed "
      "cases, by construction). \"Agrees with truth\": the suggested value, read at 0.5, is the simulator's ground "
      "truth of that concept at that frame (the concept layer had misread it). \"Counterfactual edits\": the fewest "
      "concepts that would have to read otherwise for the tree to choose the expert skill (exact over the tree's "
      "leaves, any leaf of that skill), mean over the wrong decisions that have one.");
  add("");
  add("| Task | H | errors | diagnosed | one concept suffices | fixed by the suggested edits | edit agrees with truth | "
      "counterfactual edits |");
  add("|---|---|---|---|---|---|---|---|");
  int te = 0, tf = 0, ta = 0;
  for (const auto& x : r.interventions) {
    add(absl::StrCat("| ", TaskName(r, x.task), " | ", x.history ? "yes" : "no", " | ", x.errors, " | ", x.diagnosed,
                     " | ", Frac(x.single_edit, x.diagnosed), " | ", Frac(x.fixed, x.errors), " | ",
                     Frac(x.truth_agrees, x.diagnosed), " | ",
                     x.counterfactuals > 0
                         ? absl::StrFormat("%.2f", static_cast<double>(x.counterfactual_edits) / x.counterfactuals)
                         : std::string("—"),
                     " |"));
    te += x.errors;
    tf += x.fixed;
    ta += x.truth_agrees;
  }
  add(absl::StrCat("| all | | ", te, " | | | ", Frac(tf, te), " | | |"));
  add("");
  // A case study like the paper's Fig. "Decision-path diagnosis": prefer Heat-Bread with history.
  const InterventionCase* pick = nullptr;
  std::string pick_task;
  int pick_seed = 0;
  // Passes: Heat-Bread with history, then any task with history, then anything; first a
  // fix that corrects a misread concept (the paper's example), then any fix.
  for (int pass = 0; pass < 6 && !pick; ++pass)
    for (const auto& x : r.interventions) {
      if (pick) break;
      if (pass % 3 == 0 && !(x.task == "heat-bread" && x.history)) continue;
      if (pass % 3 == 1 && !x.history) continue;
      for (const auto& [seed, c] : x.cases)
        if (c.fixed && (pass >= 3 || c.truth_agrees)) {
          pick = &c;
          pick_task = x.task;
          pick_seed = seed;
          break;
        }
    }
  if (pick) {
    add(absl::StrFormat("Case study (%s, seed %d, test episode %d, step %d): expected `%s`, predicted `%s`.",
                        TaskName(r, pick_task), pick_seed, pick->episode, pick->step + 1, pick->expected,
                        pick->predicted));
    add("");
    add(absl::StrCat("- path before: ", absl::StrJoin(pick->path_before, " → "), " → **", pick->predicted, "**"));
    add(absl::StrFormat("- divergent concept: `%s%s` = %.3f vs threshold %.3f; set to %.4g (ground truth %d)%s",
                        pick->is_history ? "prev_" : "", pick->concept_name, pick->value, pick->threshold,
                        pick->suggested, pick->truth,
                        pick->edits > 1 ? absl::StrCat(", with ", pick->edits - 1, " other concept(s) the path needs") : ""));
    add(absl::StrCat("- path after: ", absl::StrJoin(pick->path_after, " → "), " → **", pick->after, "**"));
    add("");
  }

}

// §5 and the closing sections: diagnostics, files, method details, notes.
void DiagnosticsSection(const ExperimentResults& r, const std::vector<std::string>& notes, std::string* out) {
  const ExperimentOptions& o = r.options;
  auto add = [out](const std::string& s) { absl::StrAppend(out, s, "\n"); };
  add("## 5. Diagnostics (not in the paper)");
  add("");
  add(absl::StrCat("Perfect perception: a tree (max depth ", o.main_depth,
                   ") fit on the VLM labels of the training frames and run on the simulator's ground-truth concepts "
                   "of the test decision frames. It separates the decision structure (history, aliasing) from "
                   "perception: the gap to ConceptTree above is what the concept layer loses."));
  add("");
  const auto [head, sep] = TaskColumns(r);
  add(head);
  add(sep);
  for (bool h : {false, true}) {
    std::string line = absl::StrCat("| ", h ? "w/ H" : "w/o H", " | oracle perception |");
    for (const auto& t : r.tasks) {
      std::string cell = "—";
      for (const auto& m : r.oracle)
        if (m.task == t.id && m.history == h)
          cell = absl::StrCat("CR ", Pct(MS(m.cr)), ", step acc. ", Pct(MS(m.step_accuracy)));
      absl::StrAppend(&line, " ", cell, " |");
    }
    add(line);
  }
  add("");

  add("## Files");
  add("");
  add("`results.json` (all numbers, per seed), this report, `depth_ablation.png`, `tree_complexity.png`, "
      "`concept_importance_<task>.png`, `tree_<task>.dot` / `.png` (ConceptTree, seed 0, with history, depth " +
      std::to_string(o.main_depth) + ").");
  add("");
  for (const auto& t : r.tasks) add(absl::StrCat("![tree ", t.name, "](tree_", t.id, ".png)"));
  add("");
  add("## Method details");
  add("");
  add("- **ConceptTree**: concept layer c = sigmoid(p ⊙ Wh + q) on the frozen encoder features, BCE on the VLM labels "
      "+ λ·CE of a linear skill head (Adam, lr 1e-3, batch 512, " +
      std::to_string(o.concept_steps) +
      " steps); CART tree (entropy, balanced class weights) on the learned concepts; with history the rows are the "
      "Cartesian product of the previous window's frames × the current window's frames.");
  add("- **ConceptSLC**: the same concept layer; glm-saga-style elastic-net head (α 0.99, lr 0.1, batch 256) over a "
      "path of " +
      std::to_string(o.linear_path_points) +
      " λ values, trained on the first training episodes and validated on the last one; the sparsest path point "
      "within 6 points of the best validation accuracy (Wong et al.).");
  add("- **VLG-CBM-style**: concept layer trained with BCE on the VLM labels only (λ = 0; VLG-CBM's positive "
      "weighting is not used), its calibrated logits standardised, the same path (batch 512) on all training "
      "episodes; the smallest-λ path point with at most 5 nonzero weights per skill (VLG-CBM's NEC = 5); no final dense "
      "fine-tuning.");
  add("- **Label-free-CBM-style**: concept layer trained on the simulated similarity scores (λ = 0) as soft targets "
      "sigmoid((s − mean_k)/std_k) through the same BCE — a substitution for Label-free CBM's cos³ similarity loss, "
      "which is likewise invariant to each concept's offset and scale; logits standardised; one sparse fit at "
      "Label-free CBM's λ = 7e-4 (α 0.99, lr 0.1, batch 256).");
  add(absl::StrCat("- History for the linear heads: the same Cartesian rows as the tree, a uniform random subset of ",
                   o.linear_max_rows,
                   " rows when there are more; at test time [c_{t-1}, c_t], the first step copying c_t."));
  if (!notes.empty()) {
    add("");
    add("## Notes");
    add("");
    for (const auto& n : notes) add("- " + n);
  }
}

}  // namespace

std::string ReportMarkdown(const ExperimentResults& r, const std::vector<std::string>& notes) {
  std::string md;
  ProtocolSection(r, &md);
  CompletionSection(r, &md);
  AblationsSection(r, &md);
  InterpretabilitySection(r, &md);
  InterventionsSection(r, &md);
  GatingSection(r, &md);
  DiagnosticsSection(r, notes, &md);
  return md;
}

absl::Status WriteOutputs(const ExperimentResults& r, const std::string& dir) {
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec) return absl::InternalError(absl::StrCat("cannot create '", dir, "': ", ec.message()));
  std::vector<std::string> notes;
  std::vector<std::string> files;
  RETURN_IF_ERROR(WritePlots(r, dir, &files));
  if (r.options.render_trees) {
    for (const auto& [task, model] : r.trees) {
      const std::string dot = tree::ExportDot(model);
      const std::string base = absl::StrCat(dir, "/tree_", task);
      RETURN_IF_ERROR(util::WriteFile(base + ".dot", dot));
      files.push_back(absl::StrCat("tree_", task, ".dot"));
      absl::Status s = tree::RenderDot(dot, base + ".png");
      if (s.ok()) {
        files.push_back(absl::StrCat("tree_", task, ".png"));
      } else if (s.code() == absl::StatusCode::kFailedPrecondition) {
        notes.push_back(absl::StrCat("Graphviz `dot` is not installed: only tree_", task,
                                     ".dot was written (render it with `dot -Tpng`)."));
      } else {
        return s;
      }
    }
  }
  RETURN_IF_ERROR(util::WriteFile(dir + "/results.json", ResultsJson(r)));
  files.push_back("results.json");
  RETURN_IF_ERROR(util::WriteFile(dir + "/report.md", ReportMarkdown(r, notes)));
  return absl::OkStatus();
}

}  // namespace concepttree::experiment
