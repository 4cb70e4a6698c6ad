// Per-column standardisation with training statistics, as glm-saga's
// NormalizedRepresentation: x' = (x − mean) / std with the unbiased (n−1)
// standard deviation.
//
// Usage:
//   ASSIGN_OR_RETURN(linear::Standardizer s, linear::Standardizer::Fit(X_train));
//   ASSIGN_OR_RETURN(Eigen::MatrixXd Xs, s.Transform(X_test));
//
// Constant columns (std == 0, or std not > 1e-12·max(1,|mean|)) get scale 1, so
// they standardise to exactly 0 and carry no weight; `constant` marks them.
//
// Thread-safety: a fitted Standardizer is an immutable value; Transform() is
// safe to call concurrently.
#pragma once

#include <vector>

#include "Eigen/Dense"
#include "absl/status/statusor.h"

namespace concepttree::linear {

struct Standardizer {
  Eigen::VectorXd mean;   // per column
  Eigen::VectorXd scale;  // unbiased std, 1 for constant columns
  std::vector<bool> constant;

  int num_features() const { return static_cast<int>(mean.size()); }

  // X: n x d with n >= 2, all finite.
  static absl::StatusOr<Standardizer> Fit(const Eigen::MatrixXd& X);
  // X: m x d (any m >= 0), all finite.
  absl::StatusOr<Eigen::MatrixXd> Transform(const Eigen::MatrixXd& X) const;
};

}  // namespace concepttree::linear
