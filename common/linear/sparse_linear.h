// Sparse elastic-net multinomial logistic regression in the style of glm-saga
// (Wong et al. 2021, used by Label-free CBM / VLG-CBM and the paper's
// ConceptSLC baseline).
//
// Objective on standardised inputs x (training mean / unbiased std):
//   F(W, b) = (1/n) Σ_i CE(softmax(W x_i + b), y_i) + λα‖W‖₁ + ½λ(1−α)‖W‖²_F
// (W: K x d, bias b unpenalised). Solver: minibatch proximal SAGA with a
// per-example table of residuals a_i = softmax(W x_i + b) − onehot(y_i):
//   g   = (1/B) Σ_{i∈B} (a_i − a_i^old) x_iᵀ + mean_j a_j^old x_jᵀ
//   W  ← soft_threshold(W − lr·g, lr·λα) / (1 + lr·λ(1−α)),   b ← b − lr·g_b
// Path: λ_max = max_{j,k} |Xᵀ(Y − Ȳ)|_{jk} / n / max(0.001, α); k values
// log-spaced from λ_max to ε·λ_max with warm starts (W, b and the SAGA table
// carry over), learning rates log-spaced from lr to lr/lr_decay_factor.
//
// Usage:
//   linear::PathOptions opt;                    // α .99, lr .1, batch 256, k 100, ε 1e-3
//   ASSIGN_OR_RETURN(auto path, linear::FitPath({X_tr, y_tr}, K, opt, &val));
//   ASSIGN_OR_RETURN(size_t i, linear::SelectSparsestWithinTolerance(path, 0.06));
//   linear::SparseLinearModel model = path.ModelAt(i);
//   ASSIGN_OR_RETURN(std::vector<int> pred, model.Predict(X_test));   // raw inputs
//   ASSIGN_OR_RETURN(auto stats, linear::ComputeSparsityStats(model.weight));
//
//   // Or one fixed λ (Label-free CBM style: lam 7e-4, α .99, lr .1, batch 256):
//   ASSIGN_OR_RETURN(auto m, linear::FitAtLambda({X, y}, K, 7e-4, linear::SagaOptions{}));
//
// Stopping (glm-saga's train_saga): with lookbehind == 0 a fit stops as soon as
// one minibatch step moves (W, b) by at most `tol` in Euclidean norm; with
// lookbehind > 0 it stops after `lookbehind` epochs in which the full-data
// objective did not improve by more than `tol` (glm-saga uses the running
// minibatch loss; we evaluate the objective exactly, once per epoch). Both stop
// at max_epochs. Minibatches are shuffled epochs without replacement, last
// batch partial; one local std::mt19937_64 seeded from SagaOptions::seed drives
// all shuffling (continued along a path), so results are reproducible.
// Initialisation: FitAtLambda starts from W = 0, b = 0 (glm-saga's GLM wrapper).
// The SAGA table starts with the exact residuals at the starting point
// (standard SAGA; glm-saga starts from a zero table, which only biases its
// first epoch). The path's first point λ_max is solved in closed form
// (W = 0, b = log class frequencies, exact there) instead of by SAGA, whose
// noise would otherwise leave the boundary coordinate slightly off zero.
//
// Sparsity statistics (paper App. "Decision Tree vs. Sparse Linear Model"):
//   NZW = #{|w_kj| > zero_threshold}; UC = #{concepts with any such weight}
//   (history inputs [c_{t−1}, c_t] map features j and j+M to concept j when
//   concepts_per_frame = M); CPS = NZW / K (mean nonzero coefficients per class).
//   zero_threshold defaults to 1e-5, the threshold glm-saga reports nnz with.
//
// Thread-safety: all functions are reentrant; models and paths are plain
// values safe for concurrent const use. Callbacks run on the calling thread;
// the cancel flag may be set from any thread.
#pragma once

#include <atomic>
#include <cstdint>
#include <functional>
#include <limits>
#include <vector>

#include "Eigen/Dense"
#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "common/linear/standardizer.h"

namespace concepttree::linear {

// Raw (unstandardised) inputs with labels in [0, K).
struct LabeledData {
  Eigen::MatrixXd X;     // n x d
  std::vector<int> y;    // n
};

struct SparseLinearModel {
  Standardizer standardizer;
  Eigen::MatrixXd weight;  // K x d, on standardised inputs.
  Eigen::VectorXd bias;    // K

  int num_classes() const { return static_cast<int>(weight.rows()); }
  int num_features() const { return static_cast<int>(weight.cols()); }
  absl::Status Validate() const;

  // Logits (n x K) for raw inputs X (n x d).
  absl::StatusOr<Eigen::MatrixXd> DecisionFunction(const Eigen::MatrixXd& X) const;
  // Softmax probabilities (n x K).
  absl::StatusOr<Eigen::MatrixXd> PredictProba(const Eigen::MatrixXd& X) const;
  // argmax class per row (lowest index on ties).
  absl::StatusOr<std::vector<int>> Predict(const Eigen::MatrixXd& X) const;
};

struct SagaOptions {
  double alpha = 0.99;          // L1 share of the elastic net, in [0, 1].
  double learning_rate = 0.1;   // SAGA step (the path's first step).
  int batch_size = 256;
  int max_epochs = 1000;
  double tol = 1e-4;
  int lookbehind = 0;           // 0: step-size criterion; > 0: objective criterion.
  uint64_t seed = 0;
  const std::atomic<bool>* cancel = nullptr;  // checked once per epoch.
};

struct FitInfo {
  int epochs = 0;          // epochs started (the last may be partial).
  bool converged = false;  // stopped by tol / lookbehind rather than max_epochs.
  double objective = 0.0;  // F(W, b) on the training data at the end.
};

struct SparsityStats {
  int used_concepts = 0;          // UC
  int nonzero_weights = 0;        // NZW
  double concepts_per_class = 0;  // CPS = NZW / K
};

struct PathPoint {
  double lambda = 0.0;
  double learning_rate = 0.0;
  Eigen::MatrixXd weight;  // K x d, standardised space
  Eigen::VectorXd bias;
  FitInfo fit;
  double train_loss = 0.0;  // F on the training set (mean CE + penalty)
  double train_accuracy = 0.0;
  bool has_validation = false;
  double val_loss = std::numeric_limits<double>::quiet_NaN();  // mean CE + penalty
  double val_accuracy = std::numeric_limits<double>::quiet_NaN();
  SparsityStats stats;
};

struct RegularizationPath {
  Standardizer standardizer;
  double lambda_max = 0.0;
  std::vector<PathPoint> points;  // decreasing λ
  SparseLinearModel ModelAt(size_t i) const;
};

struct PathOptions {
  SagaOptions saga;
  int num_lambdas = 100;          // k
  double epsilon = 1e-3;          // λ_min = ε·λ_max
  double lr_decay_factor = 50.0;  // last lr = saga.learning_rate / factor
  bool append_zero_lambda = false;  // glm-saga's do_zero (adds λ = 0 last)
  double zero_threshold = 1e-5;     // for the per-point SparsityStats
  int concepts_per_frame = 0;       // UC mapping, see ComputeSparsityStats
  // After each path point: (point, index, total).
  std::function<void(const PathPoint&, int, int)> on_point;
};

// λ_max on standardised X (n x d), labels in [0, K).
absl::StatusOr<double> LambdaMax(const Eigen::MatrixXd& X_std, const std::vector<int>& y,
                                 int num_classes, double alpha);

// F(W, b) on standardised X.
absl::StatusOr<double> ElasticNetObjective(const Eigen::MatrixXd& X_std,
                                           const std::vector<int>& y, const Eigen::MatrixXd& W,
                                           const Eigen::VectorXd& b, double lambda, double alpha);

// Largest violation of the optimality conditions of F at (W, b):
//   bias: |∂_b CE|; w ≠ 0: |∂_w CE + λ(1−α)w + λα·sign w|; w = 0: max(0, |∂_w CE| − λα).
// 0 at the exact optimum; a solver-independent check of a solution.
absl::StatusOr<double> OptimalityViolation(const Eigen::MatrixXd& X_std,
                                           const std::vector<int>& y, const Eigen::MatrixXd& W,
                                           const Eigen::VectorXd& b, double lambda,
                                           double alpha);

// One fixed λ from zero initialisation. num_classes 0: max(y) + 1 (must be >= 2).
absl::StatusOr<SparseLinearModel> FitAtLambda(const LabeledData& train, int num_classes,
                                              double lambda, const SagaOptions& options,
                                              FitInfo* info = nullptr);

// The whole path; `validation` (raw inputs) is optional and enables selection.
absl::StatusOr<RegularizationPath> FitPath(const LabeledData& train, int num_classes,
                                           const PathOptions& options,
                                           const LabeledData* validation = nullptr);

// Wong et al.: among path points whose validation accuracy is at least
// best − max_accuracy_drop (a fraction: 0.06 = 6 points), the one with the
// fewest nonzero weights; ties go to the higher validation accuracy, then to
// the larger λ. FAILED_PRECONDITION if the path has no validation figures.
absl::StatusOr<size_t> SelectSparsestWithinTolerance(const RegularizationPath& path,
                                                     double max_accuracy_drop = 0.06);

// UC / NZW / CPS of a K x d weight matrix. concepts_per_frame = M > 0 maps
// feature j to concept j mod M for UC (d must be a multiple of M).
absl::StatusOr<SparsityStats> ComputeSparsityStats(const Eigen::MatrixXd& weight,
                                                   double zero_threshold = 1e-5,
                                                   int concepts_per_frame = 0);

// Fraction of rows whose predicted class equals y.
absl::StatusOr<double> Accuracy(const SparseLinearModel& model, const LabeledData& data);

}  // namespace concepttree::linear
