#include "common/concept/feature_transform.h"

#include <algorithm>
#include <cmath>

#include "Eigen/Eigenvalues"
#include "absl/strings/str_cat.h"

namespace concepttree::concept_layer {

Eigen::MatrixXd FeatureTransform::Apply(const Eigen::MatrixXd& H) const {
  Eigen::MatrixXd S = (H.rowwise() - mean.transpose()) * inv_scale.asDiagonal();
  if (!projects()) return S;
  return S * projection.transpose();
}

ConceptLayer FeatureTransform::FoldIntoLayer(const ConceptLayer& layer_z) const {
  ConceptLayer out;
  out.W = projects() ? Eigen::MatrixXd(layer_z.W * projection) : layer_z.W;
  out.W = out.W * inv_scale.asDiagonal();
  out.p = layer_z.p;
  out.q = layer_z.q - layer_z.p.cwiseProduct(out.W * mean);
  return out;
}

absl::StatusOr<FeatureTransform> FitFeatureTransform(const Eigen::MatrixXd& H, const FeatureTransformOptions& o) {
  if (H.rows() == 0 || H.cols() == 0)
    return absl::InvalidArgumentError(absl::StrCat("feature transform needs a non-empty feature matrix, got ",
                                                   H.rows(), " x ", H.cols()));
  if (!H.allFinite()) return absl::InvalidArgumentError("feature transform: the features hold NaN or inf");
  if (o.max_dim < 0) return absl::InvalidArgumentError(absl::StrCat("max_dim must be >= 0, got ", o.max_dim));
  const Eigen::Index n = H.rows(), d = H.cols();
  FeatureTransform t;
  // Centring is always safe (the layer's offset q absorbs it); scaling only when asked.
  t.mean = H.colwise().mean().transpose();
  t.inv_scale = Eigen::VectorXd::Ones(d);
  if (o.standardize) {
    const Eigen::VectorXd var = (H.rowwise() - t.mean.transpose()).array().square().colwise().mean().transpose();
    for (Eigen::Index j = 0; j < d; ++j) {
      const double sd = std::sqrt(var(j));
      t.inv_scale(j) = sd > 1e-8 * (1.0 + std::abs(t.mean(j))) ? 1.0 / sd : 0.0;
    }
  }
  if (o.max_dim == 0 || d <= o.max_dim) return t;

  // Principal components from the N x N Gram matrix of the standardised features.
  const Eigen::MatrixXd S = (H.rowwise() - t.mean.transpose()) * t.inv_scale.asDiagonal();
  const Eigen::MatrixXd G = S * S.transpose();
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(G);
  if (eig.info() != Eigen::Success) return absl::InternalError("feature transform: eigen decomposition failed");
  const Eigen::VectorXd& lambda = eig.eigenvalues();  // ascending
  const double top = std::max(lambda(n - 1), 0.0);
  std::vector<Eigen::Index> keep;
  for (Eigen::Index i = n - 1; i >= 0 && static_cast<int>(keep.size()) < o.max_dim; --i)
    if (lambda(i) > 1e-10 * top && lambda(i) > 0) keep.push_back(i);
  if (keep.empty()) return t;  // every feature constant: nothing to project
  // Unit directions v_k = S^T u_k / sqrt(lambda_k); one global scale gives the kept
  // components a mean variance of 1 while keeping their relative sizes (so an L2 penalty
  // on the layer still favours the high-variance directions, as it would on S).
  const Eigen::Index k = static_cast<Eigen::Index>(keep.size());
  Eigen::MatrixXd U(n, k);
  double kept_variance = 0;
  for (Eigen::Index c = 0; c < k; ++c) {
    U.col(c) = eig.eigenvectors().col(keep[c]) / std::sqrt(lambda(keep[c]));
    kept_variance += lambda(keep[c]) / static_cast<double>(n);
  }
  // Without standardisation the projection is a pure rotation (the features keep their units).
  const double scale = o.standardize ? std::sqrt(static_cast<double>(k) / kept_variance) : 1.0;
  t.projection = scale * (U.transpose() * S);
  return t;
}

}  // namespace concepttree::concept_layer
