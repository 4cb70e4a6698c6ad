// Concept layer of ConceptTree (paper Sec. 3.3): a linear projection of the
// encoder feature followed by a per-concept sigmoid calibration, plus the
// linear "skill head" that is used only as a training regulariser.
//
//   h ∈ R^d  →  z = W h  (W: M×d)  →  c_k = sigmoid(p_k z_k + q_k) ∈ (0,1)
//   skill head f(c) = A c + b      (A: K×M, b: K), logits over K skills
//
// Usage:
//   concept_layer::ConceptLayer layer = ...;        // e.g. from Train()
//   ASSIGN_OR_RETURN(Eigen::VectorXd c, layer.Forward(h));           // one frame
//   ASSIGN_OR_RETURN(Eigen::MatrixXd C, layer.ForwardBatch(H));      // rows = frames
//
//   concept_layer::LossConfig cfg{.lambda = 0.1};
//   concept_layer::Gradients g;
//   ASSIGN_OR_RETURN(auto parts, ComputeLossAndGradients(layer, head, H, Y, skills, cfg, &g));
//
// Loss normalisation (see LossConfig):
//   loss = BCE + λ·CE, with
//   BCE  = (1/N) Σ_i r(BCE_i1..BCE_iM), r = mean over concepts (default, PyTorch
//          nn.BCELoss 'mean' over the N×M elements) or sum over concepts
//          (the paper's Σ_t BCE(c_t, y_t) per sample, averaged over the batch);
//   CE   = (1/N) Σ_i CE(softmax(A c_i + b), a*_i)  (nn.CrossEntropyLoss 'mean').
//   BCE is evaluated in logit form, softplus(u) − y·u with u = p z + q, which
//   equals −[y log σ(u) + (1−y) log(1−σ(u))] without the log(0) clamp.
//
// Thread-safety: ConceptLayer / SkillHead are plain values; const methods and
// the free functions are safe to call concurrently on shared const objects.
#pragma once

#include <vector>

#include "Eigen/Dense"
#include "absl/status/status.h"
#include "absl/status/statusor.h"

namespace concepttree::concept_layer {

struct ConceptLayer {
  Eigen::MatrixXd W;  // M x d projection.
  Eigen::VectorXd p;  // M calibration scales.
  Eigen::VectorXd q;  // M calibration offsets.

  int num_concepts() const { return static_cast<int>(W.rows()); }
  int input_dim() const { return static_cast<int>(W.cols()); }

  // Shapes consistent (p, q of size M), M > 0, d > 0, all values finite.
  absl::Status Validate() const;

  // c for one feature vector h (size d). Errors on size mismatch or NaN/inf.
  absl::StatusOr<Eigen::VectorXd> Forward(const Eigen::VectorXd& h) const;
  // C (N x M) for features H (N x d, one sample per row).
  absl::StatusOr<Eigen::MatrixXd> ForwardBatch(const Eigen::MatrixXd& H) const;
  // Pre-sigmoid calibrated logits u = p ⊙ (W h) + q for H (N x M).
  absl::StatusOr<Eigen::MatrixXd> Logits(const Eigen::MatrixXd& H) const;
};

// Linear classifier on concepts, used only during concept-layer training.
struct SkillHead {
  Eigen::MatrixXd A;  // K x M.
  Eigen::VectorXd b;  // K.

  int num_skills() const { return static_cast<int>(A.rows()); }
  int num_concepts() const { return static_cast<int>(A.cols()); }

  absl::Status Validate() const;
  // Skill logits S (N x K) for concepts C (N x M).
  absl::StatusOr<Eigen::MatrixXd> Logits(const Eigen::MatrixXd& C) const;
};

enum class BceReduction {
  kMeanOverConcepts,  // default: BCE averaged over the N×M elements.
  kSumOverConcepts,   // BCE summed over the M concepts, averaged over samples.
};

struct LossConfig {
  double lambda = 0.1;  // weight of the skill-aware CE term (>= 0).
  BceReduction bce_reduction = BceReduction::kMeanOverConcepts;
};

struct LossParts {
  double loss = 0.0;  // bce + lambda * ce
  double bce = 0.0;
  double ce = 0.0;    // 0 when no skill labels are given.
};

// Gradients of LossParts::loss with the shapes of the parameters.
struct Gradients {
  Eigen::MatrixXd W;
  Eigen::VectorXd p, q;
  Eigen::MatrixXd A;
  Eigen::VectorXd b;
};

// Checks the training inputs against the layer / head:
//   H: N x d (N > 0, finite), Y: N x M with values in [0,1] (finite),
//   skills: empty (allowed only if lambda == 0) or N ids in [0, K).
// `head` may be null when skills are empty.
absl::Status ValidateTrainingInputs(const ConceptLayer& layer, const SkillHead* head,
                                    const Eigen::MatrixXd& H, const Eigen::MatrixXd& Y,
                                    const std::vector<int>& skills, const LossConfig& config);

// Loss on (H, Y, skills). `skills` may be empty when config.lambda == 0; then
// ce = 0 and the head is not used (it may be empty).
absl::StatusOr<LossParts> ComputeLoss(const ConceptLayer& layer, const SkillHead& head,
                                      const Eigen::MatrixXd& H, const Eigen::MatrixXd& Y,
                                      const std::vector<int>& skills,
                                      const LossConfig& config);

// Loss and analytic gradients. With lambda == 0 the W/p/q gradients do not
// depend on the head at all, and the head gradients are zero.
absl::StatusOr<LossParts> ComputeLossAndGradients(const ConceptLayer& layer,
                                                  const SkillHead& head,
                                                  const Eigen::MatrixXd& H,
                                                  const Eigen::MatrixXd& Y,
                                                  const std::vector<int>& skills,
                                                  const LossConfig& config,
                                                  Gradients* grads);

// Fraction of (sample, concept) pairs with 1[c > threshold] == 1[y > 0.5],
// per concept (size M). Y entries in [0,1].
absl::StatusOr<Eigen::VectorXd> ConceptAccuracy(const ConceptLayer& layer,
                                                const Eigen::MatrixXd& H,
                                                const Eigen::MatrixXd& Y,
                                                double threshold = 0.5);

namespace internal {
// Unchecked loss / gradients on already validated inputs (hot path of the
// trainer). grads == nullptr computes the loss only.
LossParts LossAndGradientsUnchecked(const ConceptLayer& layer, const SkillHead& head,
                                    const Eigen::MatrixXd& H, const Eigen::MatrixXd& Y,
                                    const std::vector<int>& skills, const LossConfig& config,
                                    Gradients* grads);
// The same from the products Z = H Wᵀ (N x M) instead of H: grads->W is left alone and
// *dZ receives dL/dZ, so the caller forms grads->W = dZᵀ H (the trainer does it in float32).
// grads == nullptr computes the loss only (dZ is then not touched).
LossParts LossFromLogits(const ConceptLayer& layer, const SkillHead& head, const Eigen::MatrixXd& Z,
                         const Eigen::MatrixXd& Y, const std::vector<int>& skills, const LossConfig& config,
                         Gradients* grads, Eigen::MatrixXd* dZ);
}  // namespace internal

}  // namespace concepttree::concept_layer
