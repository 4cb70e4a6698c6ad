// The first non-finite entry of a matrix or vector, as an INVALID_ARGUMENT that names it:
//   RETURN_IF_ERROR(util::CheckFinite(H, "features"));   // "features(3,17) = nan is not finite"
// Header-only; the caller links Eigen.
#pragma once

#include <cmath>

#include "Eigen/Core"
#include "absl/status/status.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/string_view.h"

namespace concepttree::util {

template <typename Derived>
absl::Status CheckFinite(const Eigen::DenseBase<Derived>& m, absl::string_view what) {
  for (Eigen::Index c = 0; c < m.cols(); ++c) {
    for (Eigen::Index r = 0; r < m.rows(); ++r) {
      const double v = static_cast<double>(m(r, c));
      if (!std::isfinite(v)) return absl::InvalidArgumentError(absl::StrCat(what, "(", r, ",", c, ") = ", v, " is not finite"));
    }
  }
  return absl::OkStatus();
}

}  // namespace concepttree::util
