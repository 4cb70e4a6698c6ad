// Held-out concept values for the decision module's training rows.
//
// A concept layer reads its own training frames almost perfectly (it has seen their labels),
// so a tree fitted on those values learns thresholds and concept choices that a new scene's
// noisier values do not follow. Held-out values show the decision module what the concept
// layer does on scenes it did not train on: the rows of each group (one training episode)
// are read by a layer trained on the other groups only.
//
//   std::vector<int> episode_of_row = ...;   // N group ids, at least two distinct
//   auto train_without = [&](const std::vector<bool>& keep) -> absl::StatusOr<ConceptLayer> {
//     ... train on the rows i with keep[i] ...
//   };
//   ASSIGN_OR_RETURN(Eigen::MatrixXd c, concept_layer::HeldOutConcepts(H, episode_of_row, train_without));
//
// Costs one layer per group. Errors: INVALID_ARGUMENT when the group ids do not match the
// rows of H or one is negative, FAILED_PRECONDITION with fewer than two groups; a failing
// trainer's status is returned as it is.
//
// Thread-safety: reentrant; `train_without` is called on the calling thread, group by group
// in increasing id order.
#pragma once

#include <functional>
#include <vector>

#include <Eigen/Dense>

#include "absl/status/statusor.h"
#include "common/concept/concept_layer.h"

namespace concepttree::concept_layer {

// Trains a layer on the rows i with keep[i] (keep has one entry per row of H).
using LayerTrainer = std::function<absl::StatusOr<ConceptLayer>(const std::vector<bool>& keep)>;

// N x M: row i is c(H_i) from the layer trained without group_of_row[i]'s rows.
absl::StatusOr<Eigen::MatrixXd> HeldOutConcepts(const Eigen::MatrixXd& features, const std::vector<int>& group_of_row,
                                                const LayerTrainer& train_without);

}  // namespace concepttree::concept_layer
