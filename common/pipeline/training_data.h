// The training data of a concept tree, assembled from what the store holds: an episode's
// frames (each in one skill window, at a window index), the annotator's labels per frame and
// the encoder's features per frame become pipeline::EpisodeData — one WindowData per step,
// frames in window order. And the one check of a trained model on held-out episodes that the
// trainer reports: every step judged on its own decision frame (window frame 0), as the
// paper's protocol runs the expected skill after an error.
//
// Usage (the trainer):
//   FrameLabels labels;
//   AddLabels(store_labels, concept_names, &labels);
//   ASSIGN_OR_RETURN(EpisodeData ed, AssembleEpisode(info, frames, features, labels, concept_names,
//                                                    encoder->dim(), annotator));
//   ASSIGN_OR_RETURN(DecisionFrameScore s, ScoreOnDecisionFrames(policy, validation));
//
// Errors name the episode and frame: DATA_LOSS for a frame outside the episode's steps,
// FAILED_PRECONDITION for a frame without features of the encoder's dimension or without a
// label for a concept.
//
// Thread-safety: pure functions over their arguments.
#pragma once

#include <cstddef>
#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "common/pipeline/concept_tree.h"
#include "concepttree/v1/common.pb.h"

namespace concepttree::pipeline {

// Frame id -> the values of the concepts in concept-set order; -1 where a concept has no label.
using FrameLabels = std::map<int64_t, std::vector<double>>;
// Frame id -> its feature vector.
using FrameFeatures = std::map<int64_t, std::vector<float>>;

// Adds one annotator's labels; labels of concepts outside `concept_names` are ignored.
void AddLabels(const std::vector<v1::Label>& labels, const std::vector<std::string>& concept_names,
               FrameLabels* out);

// One episode's windows: frames grouped by step, sorted by window index, each with its
// features (exactly `feature_dim` values) and its labels (every concept). `annotator` only
// names the labels in errors.
absl::StatusOr<EpisodeData> AssembleEpisode(const v1::Episode& info, const std::vector<v1::Frame>& frames,
                                            const FrameFeatures& features, const FrameLabels& labels,
                                            const std::vector<std::string>& concept_names, int feature_dim,
                                            const std::string& annotator);

// How many of `episodes` episodes the validation split takes: none for one episode or a
// fraction <= 0, otherwise max(1, floor(fraction · episodes)); the last ones are validation.
size_t ValidationEpisodeCount(size_t episodes, double fraction);

struct DecisionFrameScore {
  double completion_rate = 0;  // mean over the episodes
  double step_accuracy = 0;    // over all steps
  int episodes = 0;
};

// The policy run on each step's decision frame (features row 0), with history from the
// previous step's concepts; at least one episode.
absl::StatusOr<DecisionFrameScore> ScoreOnDecisionFrames(const ConceptTreePolicy& policy,
                                                         const std::vector<EpisodeData>& episodes);

}  // namespace concepttree::pipeline
