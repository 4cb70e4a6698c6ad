#include "common/util/finite.h"
#include "common/linear/standardizer.h"

#include <cmath>

#include "absl/strings/str_cat.h"

namespace concepttree::linear {
namespace {


}  // namespace

absl::StatusOr<Standardizer> Standardizer::Fit(const Eigen::MatrixXd& X) {
  if (X.rows() < 2) {
    return absl::InvalidArgumentError(absl::StrCat(
        "standardiser needs at least 2 rows for an unbiased std, got ", X.rows()));
  }
  if (X.cols() == 0) return absl::InvalidArgumentError("standardiser got 0 columns");
  if (auto s = util::CheckFinite(X, "X"); !s.ok()) return s;
  Standardizer st;
  const double n = static_cast<double>(X.rows());
  st.mean = X.colwise().mean().transpose();
  st.scale.resize(X.cols());
  st.constant.assign(X.cols(), false);
  for (Eigen::Index c = 0; c < X.cols(); ++c) {
    const double ss = (X.col(c).array() - st.mean(c)).square().sum();
    const double sd = std::sqrt(ss / (n - 1.0));
    if (!(sd > 1e-12 * std::max(1.0, std::abs(st.mean(c))))) {
      st.scale(c) = 1.0;
      st.constant[c] = true;
    } else {
      st.scale(c) = sd;
    }
  }
  return st;
}

absl::StatusOr<Eigen::MatrixXd> Standardizer::Transform(const Eigen::MatrixXd& X) const {
  if (X.cols() != mean.size()) {
    return absl::InvalidArgumentError(absl::StrCat(
        "input has ", X.cols(), " columns but the standardiser was fitted on ", mean.size()));
  }
  if (auto s = util::CheckFinite(X, "X"); !s.ok()) return s;
  Eigen::MatrixXd out = X.rowwise() - mean.transpose();
  out.array().rowwise() /= scale.transpose().array();
  for (Eigen::Index c = 0; c < X.cols(); ++c) {
    if (constant[c]) out.col(c).setZero();
  }
  return out;
}

}  // namespace concepttree::linear
