#include "common/concept/concept_layer.h"

#include <cmath>
#include <string>

#include "absl/strings/str_cat.h"
#include "common/util/finite.h"
#include "common/util/status_macros.h"

namespace concepttree::concept_layer {
namespace {


// Numerically stable log(1 + exp(u)).
inline double Softplus(double u) { return std::max(u, 0.0) + std::log1p(std::exp(-std::abs(u))); }

inline double Sigmoid(double u) {
  if (u >= 0) return 1.0 / (1.0 + std::exp(-u));
  const double e = std::exp(u);
  return e / (1.0 + e);
}

}  // namespace

absl::Status ConceptLayer::Validate() const {
  if (W.rows() == 0 || W.cols() == 0) {
    return absl::InvalidArgumentError(absl::StrCat(
        "concept layer W must be non-empty, got ", W.rows(), "x", W.cols()));
  }
  if (p.size() != W.rows() || q.size() != W.rows()) {
    return absl::InvalidArgumentError(
        absl::StrCat("concept layer: W is ", W.rows(), "x", W.cols(), " but p has ", p.size(),
                     " and q has ", q.size(), " entries (want ", W.rows(), ")"));
  }
  RETURN_IF_ERROR(util::CheckFinite(W, "W"));
  RETURN_IF_ERROR(util::CheckFinite(p, "p"));
  RETURN_IF_ERROR(util::CheckFinite(q, "q"));
  return absl::OkStatus();
}

absl::StatusOr<Eigen::MatrixXd> ConceptLayer::Logits(const Eigen::MatrixXd& H) const {
  RETURN_IF_ERROR(Validate());
  if (H.cols() != W.cols()) {
    return absl::InvalidArgumentError(absl::StrCat("features have ", H.cols(),
                                                   " columns but the concept layer expects d=",
                                                   W.cols()));
  }
  RETURN_IF_ERROR(util::CheckFinite(H, "features"));
  Eigen::MatrixXd U = H * W.transpose();
  U.array().rowwise() *= p.transpose().array();
  U.array().rowwise() += q.transpose().array();
  return U;
}

absl::StatusOr<Eigen::MatrixXd> ConceptLayer::ForwardBatch(const Eigen::MatrixXd& H) const {
  ASSIGN_OR_RETURN(Eigen::MatrixXd U, Logits(H));
  return U.unaryExpr([](double u) { return Sigmoid(u); }).eval();
}

absl::StatusOr<Eigen::VectorXd> ConceptLayer::Forward(const Eigen::VectorXd& h) const {
  RETURN_IF_ERROR(Validate());
  if (h.size() != W.cols()) {
    return absl::InvalidArgumentError(absl::StrCat(
        "feature vector has size ", h.size(), " but the concept layer expects d=", W.cols()));
  }
  RETURN_IF_ERROR(util::CheckFinite(h, "feature"));
  Eigen::VectorXd u = (W * h).cwiseProduct(p) + q;
  return u.unaryExpr([](double x) { return Sigmoid(x); }).eval();
}

absl::Status SkillHead::Validate() const {
  if (A.rows() == 0 || A.cols() == 0) {
    return absl::InvalidArgumentError(
        absl::StrCat("skill head A must be non-empty, got ", A.rows(), "x", A.cols()));
  }
  if (b.size() != A.rows()) {
    return absl::InvalidArgumentError(absl::StrCat("skill head: A is ", A.rows(), "x", A.cols(),
                                                   " but b has ", b.size(), " entries"));
  }
  RETURN_IF_ERROR(util::CheckFinite(A, "A"));
  RETURN_IF_ERROR(util::CheckFinite(b, "b"));
  return absl::OkStatus();
}

absl::StatusOr<Eigen::MatrixXd> SkillHead::Logits(const Eigen::MatrixXd& C) const {
  RETURN_IF_ERROR(Validate());
  if (C.cols() != A.cols()) {
    return absl::InvalidArgumentError(absl::StrCat(
        "concepts have ", C.cols(), " columns but the skill head expects M=", A.cols()));
  }
  RETURN_IF_ERROR(util::CheckFinite(C, "concepts"));
  Eigen::MatrixXd S = C * A.transpose();
  S.rowwise() += b.transpose();
  return S;
}

absl::Status ValidateTrainingInputs(const ConceptLayer& layer, const SkillHead* head,
                                    const Eigen::MatrixXd& H, const Eigen::MatrixXd& Y,
                                    const std::vector<int>& skills, const LossConfig& config) {
  if (!(config.lambda >= 0.0) || !std::isfinite(config.lambda)) {
    return absl::InvalidArgumentError(
        absl::StrCat("lambda must be finite and >= 0, got ", config.lambda));
  }
  RETURN_IF_ERROR(layer.Validate());
  if (H.rows() == 0) return absl::InvalidArgumentError("no training samples (features has 0 rows)");
  if (H.cols() != layer.input_dim()) {
    return absl::InvalidArgumentError(absl::StrCat(
        "features are ", H.rows(), "x", H.cols(), " but the concept layer expects d=",
        layer.input_dim()));
  }
  if (Y.rows() != H.rows() || Y.cols() != layer.num_concepts()) {
    return absl::InvalidArgumentError(absl::StrCat(
        "concept labels are ", Y.rows(), "x", Y.cols(), " but want ", H.rows(), "x",
        layer.num_concepts(), " (samples x concepts)"));
  }
  RETURN_IF_ERROR(util::CheckFinite(H, "features"));
  for (Eigen::Index c = 0; c < Y.cols(); ++c) {
    for (Eigen::Index r = 0; r < Y.rows(); ++r) {
      const double y = Y(r, c);
      if (!(y >= 0.0 && y <= 1.0)) {
        return absl::InvalidArgumentError(absl::StrCat("concept label (sample ", r, ", concept ",
                                                       c, ") = ", y, " is not in [0,1]"));
      }
    }
  }
  if (skills.empty()) {
    if (config.lambda != 0.0) {
      return absl::InvalidArgumentError(absl::StrCat(
          "skill labels are required when lambda > 0 (lambda = ", config.lambda, ")"));
    }
    return absl::OkStatus();
  }
  if (static_cast<Eigen::Index>(skills.size()) != H.rows()) {
    return absl::InvalidArgumentError(absl::StrCat("got ", skills.size(), " skill labels for ",
                                                   H.rows(), " samples"));
  }
  if (head == nullptr) return absl::InvalidArgumentError("skill labels given but no skill head");
  RETURN_IF_ERROR(head->Validate());
  if (head->num_concepts() != layer.num_concepts()) {
    return absl::InvalidArgumentError(absl::StrCat("skill head takes ", head->num_concepts(),
                                                   " concepts but the layer has ",
                                                   layer.num_concepts()));
  }
  const int k = head->num_skills();
  for (size_t i = 0; i < skills.size(); ++i) {
    if (skills[i] < 0 || skills[i] >= k) {
      return absl::InvalidArgumentError(absl::StrCat("skill label of sample ", i, " is ",
                                                     skills[i], ", not in [0, ", k, ")"));
    }
  }
  return absl::OkStatus();
}

namespace internal {

LossParts LossFromLogits(const ConceptLayer& layer, const SkillHead& head, const Eigen::MatrixXd& Z,
                         const Eigen::MatrixXd& Y, const std::vector<int>& skills, const LossConfig& config,
                         Gradients* grads, Eigen::MatrixXd* dZ) {
  const Eigen::Index n = Z.rows();
  const Eigen::Index m = layer.W.rows();
  const double bce_denom =
      static_cast<double>(n) *
      (config.bce_reduction == BceReduction::kMeanOverConcepts ? static_cast<double>(m) : 1.0);

  Eigen::ArrayXXd U = Z.array();
  U.rowwise() *= layer.p.transpose().array();
  U.rowwise() += layer.q.transpose().array();
  const Eigen::ArrayXXd C = U.unaryExpr([](double u) { return Sigmoid(u); });

  LossParts parts;
  parts.bce =
      (U.unaryExpr([](double u) { return Softplus(u); }) - Y.array() * U).sum() / bce_denom;

  Eigen::ArrayXXd dU;
  if (grads != nullptr) dU = (C - Y.array()) / bce_denom;

  if (!skills.empty()) {
    const Eigen::Index k = head.A.rows();
    Eigen::MatrixXd S(n, k);
    S.noalias() = C.matrix() * head.A.transpose();
    S.rowwise() += head.b.transpose();
    const Eigen::VectorXd smax = S.rowwise().maxCoeff();
    Eigen::MatrixXd E = (S.colwise() - smax).array().exp().matrix();
    const Eigen::VectorXd esum = E.rowwise().sum();
    double ce_sum = 0.0;
    for (Eigen::Index i = 0; i < n; ++i) {
      ce_sum += smax(i) + std::log(esum(i)) - S(i, skills[i]);
    }
    parts.ce = ce_sum / static_cast<double>(n);

    if (grads != nullptr) {
      if (config.lambda != 0.0) {
        // dL/dS = λ/N (softmax(S) − onehot(a*)).
        Eigen::MatrixXd G = E.array().colwise() / esum.array();
        for (Eigen::Index i = 0; i < n; ++i) G(i, skills[i]) -= 1.0;
        G *= config.lambda / static_cast<double>(n);
        grads->A.noalias() = G.transpose() * C.matrix();
        grads->b = G.colwise().sum().transpose();
        Eigen::MatrixXd dC(n, m);
        dC.noalias() = G * head.A;
        dU += dC.array() * C * (1.0 - C);
      } else {
        grads->A = Eigen::MatrixXd::Zero(head.A.rows(), head.A.cols());
        grads->b = Eigen::VectorXd::Zero(head.b.size());
      }
    }
  } else if (grads != nullptr) {
    grads->A = Eigen::MatrixXd::Zero(head.A.rows(), head.A.cols());
    grads->b = Eigen::VectorXd::Zero(head.b.size());
  }
  parts.loss = parts.bce + config.lambda * parts.ce;

  if (grads != nullptr) {
    grads->p = (dU * Z.array()).colwise().sum().transpose().matrix();
    grads->q = dU.colwise().sum().transpose().matrix();
    dU.rowwise() *= layer.p.transpose().array();
    *dZ = dU.matrix();
  }
  return parts;
}

LossParts LossAndGradientsUnchecked(const ConceptLayer& layer, const SkillHead& head,
                                    const Eigen::MatrixXd& H, const Eigen::MatrixXd& Y,
                                    const std::vector<int>& skills, const LossConfig& config,
                                    Gradients* grads) {
  Eigen::MatrixXd Z(H.rows(), layer.W.rows());
  Z.noalias() = H * layer.W.transpose();
  Eigen::MatrixXd dZ;
  const LossParts parts = LossFromLogits(layer, head, Z, Y, skills, config, grads, &dZ);
  if (grads != nullptr) grads->W.noalias() = dZ.transpose() * H;
  return parts;
}

}  // namespace internal

absl::StatusOr<LossParts> ComputeLoss(const ConceptLayer& layer, const SkillHead& head,
                                      const Eigen::MatrixXd& H, const Eigen::MatrixXd& Y,
                                      const std::vector<int>& skills,
                                      const LossConfig& config) {
  RETURN_IF_ERROR(ValidateTrainingInputs(layer, &head, H, Y, skills, config));
  return internal::LossAndGradientsUnchecked(layer, head, H, Y, skills, config, nullptr);
}

absl::StatusOr<LossParts> ComputeLossAndGradients(const ConceptLayer& layer,
                                                  const SkillHead& head,
                                                  const Eigen::MatrixXd& H,
                                                  const Eigen::MatrixXd& Y,
                                                  const std::vector<int>& skills,
                                                  const LossConfig& config,
                                                  Gradients* grads) {
  if (grads == nullptr) return absl::InvalidArgumentError("grads must not be null");
  RETURN_IF_ERROR(ValidateTrainingInputs(layer, &head, H, Y, skills, config));
  return internal::LossAndGradientsUnchecked(layer, head, H, Y, skills, config, grads);
}

absl::StatusOr<Eigen::VectorXd> ConceptAccuracy(const ConceptLayer& layer,
                                                const Eigen::MatrixXd& H,
                                                const Eigen::MatrixXd& Y, double threshold) {
  ASSIGN_OR_RETURN(Eigen::MatrixXd C, layer.ForwardBatch(H));
  if (H.rows() == 0) return absl::InvalidArgumentError("no samples to evaluate");
  if (Y.rows() != C.rows() || Y.cols() != C.cols()) {
    return absl::InvalidArgumentError(absl::StrCat("concept labels are ", Y.rows(), "x",
                                                   Y.cols(), " but predictions are ", C.rows(),
                                                   "x", C.cols()));
  }
  Eigen::VectorXd acc(C.cols());
  for (Eigen::Index k = 0; k < C.cols(); ++k) {
    int correct = 0;
    for (Eigen::Index i = 0; i < C.rows(); ++i) {
      const double y = Y(i, k);
      if (!(y >= 0.0 && y <= 1.0)) {
        return absl::InvalidArgumentError(absl::StrCat("concept label (sample ", i, ", concept ",
                                                       k, ") = ", y, " is not in [0,1]"));
      }
      correct += ((C(i, k) > threshold) == (y > 0.5)) ? 1 : 0;
    }
    acc(k) = static_cast<double>(correct) / static_cast<double>(C.rows());
  }
  return acc;
}

}  // namespace concepttree::concept_layer
