// The concept layer's input conditioning: per-feature standardisation of the encoder
// features, and for wide features (a pretrained CNN's pooled pyramid, 10^4 dimensions) a
// whitened projection onto the leading principal components of the training features.
// Both are fitted on the training features only and then folded into the concept layer
// (FoldIntoLayer), so a trained model is still c = sigmoid(p ⊙ W h + q) on the raw
// encoder output: the model file, the concept service and the policy need nothing new.
//
//   FeatureTransform t;
//   ASSIGN_OR_RETURN(t, FitFeatureTransform(H, {.max_dim = 512}));   // H: N x d
//   Eigen::MatrixXd Z = t.Apply(H);                                  // N x t.output_dim()
//   ... train a ConceptLayer `layer_z` on Z ...
//   ConceptLayer layer = t.FoldIntoLayer(layer_z);   // layer.Forward(h) == layer_z.Forward(t(h))
//
// Standardisation: z_j = (h_j − mean_j) / std_j with the population std; a feature with
// std below 1e-8 · (1 + |mean|) is constant on the training set and gets weight 0.
// Projection (only when d > max_dim): the top K = min(max_dim, N − 1) eigenvectors of the
// standardised features' covariance, computed from the N x N Gram matrix (N ≪ d), each
// components scaled by one factor to a mean variance of 1 (with standardisation; without it
// the projection is a pure rotation and the features keep their units). Components whose
// variance is below 1e-10 of the largest are dropped.
//
// Thread-safety: a FeatureTransform is a plain value; its const methods are safe to share.
#pragma once

#include "Eigen/Dense"
#include "absl/status/statusor.h"
#include "common/concept/concept_layer.h"

namespace concepttree::concept_layer {

struct FeatureTransformOptions {
  bool standardize = true;
  // Project onto at most this many whitened principal components when the feature
  // dimension exceeds it; 0 = never project.
  int max_dim = 512;
};

struct FeatureTransform {
  Eigen::VectorXd mean;        // d (zeros when not standardising)
  Eigen::VectorXd inv_scale;   // d: 1 / std (0 for constant features; ones when not standardising)
  Eigen::MatrixXd projection;  // K x d on standardised features, or empty (identity)

  int input_dim() const { return static_cast<int>(mean.size()); }
  int output_dim() const { return projection.size() ? static_cast<int>(projection.rows()) : input_dim(); }
  bool projects() const { return projection.size() > 0; }

  // Z = T((H − mean) · diag(inv_scale)), one row per sample.
  Eigen::MatrixXd Apply(const Eigen::MatrixXd& H) const;
  // The layer on raw features equal to `layer_z` on transformed ones: W = W_z · T · diag(s),
  // q = q_z − p ⊙ (W · mean).
  ConceptLayer FoldIntoLayer(const ConceptLayer& layer_z) const;
};

// InvalidArgument for an empty or non-finite H or a negative max_dim.
absl::StatusOr<FeatureTransform> FitFeatureTransform(const Eigen::MatrixXd& H, const FeatureTransformOptions& options);

}  // namespace concepttree::concept_layer
