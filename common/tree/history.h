// The paper's temporal input  c~_t = [c_{t-1}, c_t]  (App. "Decision tree training").
//
// Training rows: for each skill step t of an episode, the Cartesian product of the
// previous skill's frames x the current skill's frames, each row labelled with the
// current skill; the first skill pairs its own frames with themselves.
// Inference: the first step of an episode copies c_t as c_{t-1}.
//
//   std::vector<Episode> eps = ...;     // per episode, its skill windows
//   ASSIGN_OR_RETURN(TrainingSet rows, BuildHistoryRows(eps, concept_names));
//   HistoryState h;                      // one per running episode
//   std::vector<double> x = h.Next(c_t); // [c_{t-1}, c_t]
//
// Feature names: the first M columns are "prev_<concept>", the next M "<concept>".
// Thread-safety: functions are pure; a HistoryState belongs to one episode.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "common/tree/tree_learner.h"

namespace concepttree::tree {

inline constexpr char kHistoryPrefix[] = "prev_";

// The frames (each a concept vector of length M) recorded while one skill ran.
struct SkillWindow {
  std::string skill;
  std::vector<std::vector<double>> frames;
};
using Episode = std::vector<SkillWindow>;

std::vector<std::string> HistoryFeatureNames(const std::vector<std::string>& concept_names);

absl::StatusOr<TrainingSet> BuildHistoryRows(const std::vector<Episode>& episodes,
                                             const std::vector<std::string>& concept_names);
// Without history: one row per frame.
absl::StatusOr<TrainingSet> BuildFrameRows(const std::vector<Episode>& episodes,
                                           const std::vector<std::string>& concept_names);

// [prev, cur]; with no previous step, [cur, cur].
std::vector<double> HistoryInput(const std::optional<std::vector<double>>& prev, const std::vector<double>& cur);

class HistoryState {
 public:
  std::vector<double> Next(const std::vector<double>& cur) {
    std::vector<double> x = HistoryInput(prev_, cur);
    prev_ = cur;
    return x;
  }
  void Reset() { prev_.reset(); }
  const std::optional<std::vector<double>>& previous() const { return prev_; }

 private:
  std::optional<std::vector<double>> prev_;
};

// Which concept a tree feature refers to, and whether it is the history copy.
struct ConceptRef {
  int concept_index = 0;
  bool is_history = false;
};
// num_concepts: M. For a tree without history (num_features == M) is_history is false.
ConceptRef ResolveFeature(int feature, int num_concepts, bool history);

}  // namespace concepttree::tree
