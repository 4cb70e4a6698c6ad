// Trainer for the concept layer (paper Sec. 3.3, App. "Training Details"):
// minimises BCE(c, y) + λ·CE(softmax(A c + b), a*) with Adam.
//
// Usage:
//   concept_layer::TrainOptions opt;           // paper defaults: Adam lr 1e-3,
//   opt.lambda = 0.1;                          // batch 512, 1000 steps
//   opt.seed = 7;
//   opt.on_progress = [](const concept_layer::TrainProgress& p) { ... };
//   std::atomic<bool> cancel{false};
//   opt.cancel = &cancel;                      // set to true from any thread
//   ASSIGN_OR_RETURN(concept_layer::TrainResult r, concept_layer::Train(H, Y, skills, opt));
//   r.layer.Forward(h);                        // r.head is for diagnostics only
//
// Conventions (all deliberate, keep them if you reimplement):
//   * Loss normalisation: see concept_layer.h (mean over batch; BCE averaged over
//     concepts by default, LossConfig::bce_reduction switches to a sum).
//   * Minibatches: shuffled epochs without replacement (like a PyTorch DataLoader
//     with shuffle=True, drop_last=False). Each epoch draws a fresh permutation;
//     the last batch of an epoch holds the remaining N mod B samples. If N < B each
//     step uses all N samples. One step = one Adam update; `steps` counts updates.
//   * Adam exactly as torch.optim.Adam (bias-corrected, no weight decay, eps
//     added to sqrt(v̂)).
//   * Initialisation (as torch.nn.Linear): W ~ U(−1/√d, 1/√d), p = 1, q = 0;
//     A ~ U(−1/√M, 1/√M), b ~ U(−1/√M, 1/√M). Or warm start from
//     TrainOptions::initial_layer / initial_head.
//   * Randomness: local std::mt19937_64 streams derived from `seed` (one for W,
//     one for the head, one for shuffling), with in-house uniform draws, so a
//     seed gives the same result on every platform and the head's stream never
//     shifts the W or batch streams (λ = 0 with or without skills is identical).
//   * With λ = 0 the skill head receives zero gradient and stays at its initial
//     value; skills may then be omitted (empty vector).
//   * Reported progress losses are those of the minibatch before the update.
//
// Thread-safety: Train() is reentrant; it only touches its arguments. The cancel
// flag may be set from another thread; the progress callback runs on the
// calling thread.
#pragma once

#include <atomic>
#include <cstdint>
#include <functional>
#include <optional>
#include <vector>

#include "Eigen/Dense"
#include "absl/status/statusor.h"
#include "common/concept/concept_layer.h"
#include "common/concept/feature_transform.h"

namespace concepttree::concept_layer {

struct TrainProgress {
  int step = 0;         // 1-based index of the update just taken.
  int total_steps = 0;
  double loss = 0.0;    // minibatch loss before the update.
  double bce = 0.0;
  double ce = 0.0;
};

struct TrainOptions {
  double lambda = 0.1;
  BceReduction bce_reduction = BceReduction::kMeanOverConcepts;
  double learning_rate = 1e-3;
  double beta1 = 0.9;
  double beta2 = 0.999;
  double adam_epsilon = 1e-8;
  int batch_size = 512;
  int steps = 1000;
  uint64_t seed = 0;
  // Number of skills K. 0: max(skills) + 1 (1 if skills are empty).
  int num_skills = 0;
  // L2 penalty on W added to its gradient (torch.optim.Adam's weight_decay); 0 = none.
  double weight_decay = 0.0;
  // Label smoothing for noisy 0/1 supervision: targets y (1 - eps) + eps / 2, eps in [0, 0.5).
  double label_smoothing = 0.0;

  // Warm start (shapes must match the data). Unset: fresh initialisation.
  std::optional<ConceptLayer> initial_layer;
  std::optional<SkillHead> initial_head;

  // Called after every `progress_every`-th step and after the last one.
  std::function<void(const TrainProgress&)> on_progress;
  int progress_every = 10;
  // Checked before every step; when true, Train returns CANCELLED.
  const std::atomic<bool>* cancel = nullptr;
};

struct TrainResult {
  ConceptLayer layer;
  SkillHead head;
  int steps = 0;
  TrainProgress last;       // last minibatch's losses.
  LossParts final_full;     // loss on the whole training set after training.
  double seconds = 0.0;     // wall time of the optimisation loop.
};

// H: N x d features, Y: N x M concept labels in [0,1] (0/1 VLM labels or soft),
// skills: N skill ids in [0, K) (may be empty iff lambda == 0).
// Errors: INVALID_ARGUMENT for bad shapes / values / options, CANCELLED when
// the cancel flag was raised (the message says after which step).
absl::StatusOr<TrainResult> Train(const Eigen::MatrixXd& H, const Eigen::MatrixXd& Y,
                                  const std::vector<int>& skills, const TrainOptions& options);

// Train on transform.Apply(H) and fold the transform into the result, so result.layer reads
// raw features H (feature_transform.h). The transform must have been fitted on d = H.cols().
absl::StatusOr<TrainResult> TrainWithTransform(const FeatureTransform& transform, const Eigen::MatrixXd& H,
                                               const Eigen::MatrixXd& Y, const std::vector<int>& skills,
                                               const TrainOptions& options);

// The initial parameters Train() would use for (d, M, K, seed).
ConceptLayer InitialLayer(int input_dim, int num_concepts, uint64_t seed);
SkillHead InitialHead(int num_concepts, int num_skills, uint64_t seed);

}  // namespace concepttree::concept_layer
