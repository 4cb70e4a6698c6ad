#include "common/util/random.h"
#include "common/util/finite.h"
#include "common/linear/sparse_linear.h"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <random>

#include "absl/strings/str_cat.h"
#include "common/util/status_macros.h"

namespace concepttree::linear {
namespace {




absl::Status CheckLabels(const Eigen::MatrixXd& X, const std::vector<int>& y, int k,
                         const char* what) {
  if (static_cast<Eigen::Index>(y.size()) != X.rows()) {
    return absl::InvalidArgumentError(
        absl::StrCat(what, ": ", y.size(), " labels for ", X.rows(), " rows"));
  }
  for (size_t i = 0; i < y.size(); ++i) {
    if (y[i] < 0 || y[i] >= k) {
      return absl::InvalidArgumentError(
          absl::StrCat(what, ": label of row ", i, " is ", y[i], ", not in [0, ", k, ")"));
    }
  }
  return absl::OkStatus();
}

absl::Status CheckAlphaLambda(double alpha, double lambda) {
  if (!(alpha >= 0.0 && alpha <= 1.0)) {
    return absl::InvalidArgumentError(absl::StrCat("alpha must be in [0,1], got ", alpha));
  }
  if (!(lambda >= 0.0) || !std::isfinite(lambda)) {
    return absl::InvalidArgumentError(absl::StrCat("lambda must be finite and >= 0, got ", lambda));
  }
  return absl::OkStatus();
}

absl::Status CheckSagaOptions(const SagaOptions& o) {
  RETURN_IF_ERROR(CheckAlphaLambda(o.alpha, 0.0));
  if (!(o.learning_rate > 0.0) || !std::isfinite(o.learning_rate)) {
    return absl::InvalidArgumentError(
        absl::StrCat("learning_rate must be finite and > 0, got ", o.learning_rate));
  }
  if (o.batch_size <= 0) {
    return absl::InvalidArgumentError(absl::StrCat("batch_size must be > 0, got ", o.batch_size));
  }
  if (o.max_epochs <= 0) {
    return absl::InvalidArgumentError(absl::StrCat("max_epochs must be > 0, got ", o.max_epochs));
  }
  if (!(o.tol >= 0.0)) return absl::InvalidArgumentError(absl::StrCat("tol must be >= 0, got ", o.tol));
  if (o.lookbehind < 0) {
    return absl::InvalidArgumentError(absl::StrCat("lookbehind must be >= 0, got ", o.lookbehind));
  }
  return absl::OkStatus();
}

// Resolves K and validates the training set.
absl::StatusOr<int> CheckTrain(const LabeledData& d, int num_classes) {
  if (d.X.rows() < 2) {
    return absl::InvalidArgumentError(
        absl::StrCat("training set needs at least 2 rows, got ", d.X.rows()));
  }
  if (d.X.cols() == 0) return absl::InvalidArgumentError("training set has 0 features");
  if (num_classes < 0) {
    return absl::InvalidArgumentError(absl::StrCat("num_classes must be >= 0, got ", num_classes));
  }
  int k = num_classes;
  if (k == 0 && !d.y.empty()) k = *std::max_element(d.y.begin(), d.y.end()) + 1;
  if (k < 2) {
    return absl::InvalidArgumentError(
        absl::StrCat("need at least 2 classes, got num_classes = ", k));
  }
  RETURN_IF_ERROR(CheckLabels(d.X, d.y, k, "training set"));
  RETURN_IF_ERROR(util::CheckFinite(d.X, "training X"));
  return k;
}

Eigen::MatrixXd OneHot(const std::vector<int>& y, int k) {
  Eigen::MatrixXd Y = Eigen::MatrixXd::Zero(static_cast<Eigen::Index>(y.size()), k);
  for (size_t i = 0; i < y.size(); ++i) Y(static_cast<Eigen::Index>(i), y[i]) = 1.0;
  return Y;
}

// Row-wise softmax of logits S, in place.
void SoftmaxRows(Eigen::MatrixXd& S) {
  for (Eigen::Index i = 0; i < S.rows(); ++i) {
    const double mx = S.row(i).maxCoeff();
    S.row(i).array() = (S.row(i).array() - mx).exp();
    S.row(i) /= S.row(i).sum();
  }
}

double MeanCe(const Eigen::MatrixXd& Xs, const std::vector<int>& y, const Eigen::MatrixXd& W,
              const Eigen::VectorXd& b) {
  Eigen::MatrixXd S = Xs * W.transpose();
  S.rowwise() += b.transpose();
  // CE_i = logsumexp(S_i) − S_i,y computed stably.
  double ce = 0.0;
  for (Eigen::Index i = 0; i < S.rows(); ++i) {
    const double mx = S.row(i).maxCoeff();
    ce += mx + std::log((S.row(i).array() - mx).exp().sum()) - S(i, y[i]);
  }
  return ce / static_cast<double>(S.rows());
}

double Penalty(const Eigen::MatrixXd& W, double lambda, double alpha) {
  return lambda * alpha * W.cwiseAbs().sum() + 0.5 * lambda * (1.0 - alpha) * W.squaredNorm();
}

double ObjectiveUnchecked(const Eigen::MatrixXd& Xs, const std::vector<int>& y,
                          const Eigen::MatrixXd& W, const Eigen::VectorXd& b, double lambda,
                          double alpha) {
  return MeanCe(Xs, y, W, b) + Penalty(W, lambda, alpha);
}

std::vector<int> ArgmaxRows(const Eigen::MatrixXd& S) {
  std::vector<int> out(S.rows());
  for (Eigen::Index i = 0; i < S.rows(); ++i) {
    Eigen::Index best = 0;
    for (Eigen::Index k = 1; k < S.cols(); ++k) {
      if (S(i, k) > S(i, best)) best = k;
    }
    out[i] = static_cast<int>(best);
  }
  return out;
}

double AccuracyUnchecked(const Eigen::MatrixXd& Xs, const std::vector<int>& y,
                         const Eigen::MatrixXd& W, const Eigen::VectorXd& b) {
  Eigen::MatrixXd S = Xs * W.transpose();
  S.rowwise() += b.transpose();
  const std::vector<int> pred = ArgmaxRows(S);
  int correct = 0;
  for (size_t i = 0; i < y.size(); ++i) correct += pred[i] == y[i] ? 1 : 0;
  return y.empty() ? 0.0 : static_cast<double>(correct) / static_cast<double>(y.size());
}

// SAGA table and gradient averages, carried along a path (warm start).
struct SagaState {
  Eigen::MatrixXd table;  // n x K residuals a_i
  Eigen::MatrixXd w_avg;  // K x d: mean_i a_i x_iᵀ
  Eigen::VectorXd b_avg;  // K:     mean_i a_i
};

// Standard SAGA initialisation: the table holds the exact residuals at the
// starting point, so the first epoch's estimates are already unbiased
// (glm-saga starts from a zero table instead).
SagaState InitialState(const Eigen::MatrixXd& Xs, const Eigen::MatrixXd& Y1h,
                       const Eigen::MatrixXd& W, const Eigen::VectorXd& b) {
  SagaState st;
  st.table = Xs * W.transpose();
  st.table.rowwise() += b.transpose();
  SoftmaxRows(st.table);
  st.table -= Y1h;
  const double inv_n = 1.0 / static_cast<double>(Xs.rows());
  st.w_avg = st.table.transpose() * Xs * inv_n;
  st.b_avg = st.table.colwise().sum().transpose() * inv_n;
  return st;
}

// Exact minimiser for λ >= λ_max: W = 0, b = log class frequencies (a class
// absent from the training set gets log(0.5 / n), a finite stand-in for −∞).
Eigen::VectorXd LogPriorBias(const std::vector<int>& y, int k) {
  Eigen::VectorXd counts = Eigen::VectorXd::Zero(k);
  for (int c : y) counts(c) += 1.0;
  const double n = static_cast<double>(y.size());
  Eigen::VectorXd b(k);
  for (int c = 0; c < k; ++c) b(c) = std::log(std::max(counts(c), 0.5) / n);
  return b;
}

absl::StatusOr<FitInfo> RunSaga(const Eigen::MatrixXd& Xs, const std::vector<int>& y,
                                const Eigen::MatrixXd& Y1h, double lambda, double lr,
                                const SagaOptions& opt, Eigen::MatrixXd& W, Eigen::VectorXd& b,
                                SagaState& state, std::mt19937_64& rng) {
  const Eigen::Index n = Xs.rows();
  const Eigen::Index batch = std::min<Eigen::Index>(opt.batch_size, n);
  const double l1 = lr * lambda * opt.alpha;
  const double shrink = 1.0 / (1.0 + lr * lambda * (1.0 - opt.alpha));
  const double tol2 = opt.tol * opt.tol;

  std::vector<int> order(n);
  std::iota(order.begin(), order.end(), 0);
  std::vector<int> idx;
  Eigen::MatrixXd Xb, S, D, Gw, Wn;
  Eigen::VectorXd bn, Db;

  FitInfo info;
  double best_obj = std::numeric_limits<double>::infinity();
  int no_improve = 0;
  for (int epoch = 0; epoch < opt.max_epochs; ++epoch) {
    if (opt.cancel != nullptr && opt.cancel->load(std::memory_order_relaxed)) {
      return absl::CancelledError(
          absl::StrCat("SAGA cancelled at epoch ", epoch, " (lambda = ", lambda, ")"));
    }
    info.epochs = epoch + 1;
    util::Shuffle(order, rng);
    for (Eigen::Index start = 0; start < n; start += batch) {
      const Eigen::Index take = std::min(batch, n - start);
      idx.assign(order.begin() + start, order.begin() + start + take);
      Xb = Xs(idx, Eigen::all);
      S.noalias() = Xb * W.transpose();
      S.rowwise() += b.transpose();
      SoftmaxRows(S);
      S -= Y1h(idx, Eigen::all);          // new residuals a_i
      D = S - state.table(idx, Eigen::all);  // a_i − a_i^old
      Gw.noalias() = D.transpose() * Xb;                   // Σ (a_i − a_i^old) x_iᵀ
      Db = D.colwise().sum().transpose();
      const double inv_b = 1.0 / static_cast<double>(take);
      const double inv_n = 1.0 / static_cast<double>(n);

      Wn = W - lr * (Gw * inv_b + state.w_avg);
      // Proximal step of the elastic net.
      Wn = Wn.unaryExpr([l1, shrink](double v) {
        const double a = std::abs(v) - l1;
        return a > 0.0 ? std::copysign(a, v) * shrink : 0.0;
      });
      bn = b - lr * (Db * inv_b + state.b_avg);

      state.table(idx, Eigen::all) = S;
      state.w_avg += Gw * inv_n;
      state.b_avg += Db * inv_n;

      const double change2 = (Wn - W).squaredNorm() + (bn - b).squaredNorm();
      W.swap(Wn);
      b.swap(bn);
      if (opt.lookbehind == 0 && change2 <= tol2) {
        info.converged = true;
        info.objective = ObjectiveUnchecked(Xs, y, W, b, lambda, opt.alpha);
        return info;
      }
    }
    if (!W.allFinite() || !b.allFinite()) {
      return absl::InternalError(absl::StrCat("SAGA diverged at epoch ", epoch,
                                              " (lambda = ", lambda, ", lr = ", lr,
                                              "); lower the learning rate"));
    }
    if (opt.lookbehind > 0) {
      const double obj = ObjectiveUnchecked(Xs, y, W, b, lambda, opt.alpha);
      if (obj + opt.tol < best_obj) {
        best_obj = obj;
        no_improve = 0;
      } else if (++no_improve >= opt.lookbehind) {
        info.converged = true;
        info.objective = obj;
        return info;
      }
    }
  }
  info.objective = ObjectiveUnchecked(Xs, y, W, b, lambda, opt.alpha);
  return info;
}

Eigen::VectorXd LogSpace(double from, double to, int k) {
  Eigen::VectorXd v(k);
  if (k == 1) {
    v(0) = from;
    return v;
  }
  const double a = std::log10(from), c = std::log10(to);
  for (int i = 0; i < k; ++i) v(i) = std::pow(10.0, a + (c - a) * i / (k - 1));
  return v;
}

}  // namespace

absl::Status SparseLinearModel::Validate() const {
  if (weight.rows() < 1 || weight.cols() < 1) {
    return absl::InvalidArgumentError(
        absl::StrCat("linear model weight is ", weight.rows(), "x", weight.cols()));
  }
  if (bias.size() != weight.rows()) {
    return absl::InvalidArgumentError(absl::StrCat("linear model: weight has ", weight.rows(),
                                                   " classes but bias has ", bias.size()));
  }
  if (standardizer.num_features() != weight.cols() || standardizer.scale.size() != weight.cols() ||
      static_cast<Eigen::Index>(standardizer.constant.size()) != weight.cols()) {
    return absl::InvalidArgumentError(
        absl::StrCat("linear model: weight has ", weight.cols(),
                     " features but the standardiser has ", standardizer.num_features()));
  }
  return absl::OkStatus();
}

absl::StatusOr<Eigen::MatrixXd> SparseLinearModel::DecisionFunction(
    const Eigen::MatrixXd& X) const {
  RETURN_IF_ERROR(Validate());
  ASSIGN_OR_RETURN(Eigen::MatrixXd Xs, standardizer.Transform(X));
  Eigen::MatrixXd S = Xs * weight.transpose();
  S.rowwise() += bias.transpose();
  return S;
}

absl::StatusOr<Eigen::MatrixXd> SparseLinearModel::PredictProba(const Eigen::MatrixXd& X) const {
  ASSIGN_OR_RETURN(Eigen::MatrixXd S, DecisionFunction(X));
  SoftmaxRows(S);
  return S;
}

absl::StatusOr<std::vector<int>> SparseLinearModel::Predict(const Eigen::MatrixXd& X) const {
  ASSIGN_OR_RETURN(Eigen::MatrixXd S, DecisionFunction(X));
  return ArgmaxRows(S);
}

absl::StatusOr<double> LambdaMax(const Eigen::MatrixXd& X_std, const std::vector<int>& y,
                                 int num_classes, double alpha) {
  RETURN_IF_ERROR(CheckAlphaLambda(alpha, 0.0));
  if (X_std.rows() == 0) return absl::InvalidArgumentError("LambdaMax: no rows");
  if (num_classes < 2) {
    return absl::InvalidArgumentError(absl::StrCat("need >= 2 classes, got ", num_classes));
  }
  RETURN_IF_ERROR(CheckLabels(X_std, y, num_classes, "LambdaMax"));
  RETURN_IF_ERROR(util::CheckFinite(X_std, "X"));
  Eigen::MatrixXd Y = OneHot(y, num_classes);
  Y.rowwise() -= Y.colwise().mean();
  const double inner = (X_std.transpose() * Y).cwiseAbs().maxCoeff();
  return inner / static_cast<double>(X_std.rows()) / std::max(0.001, alpha);
}

absl::StatusOr<double> ElasticNetObjective(const Eigen::MatrixXd& X_std,
                                           const std::vector<int>& y, const Eigen::MatrixXd& W,
                                           const Eigen::VectorXd& b, double lambda,
                                           double alpha) {
  RETURN_IF_ERROR(CheckAlphaLambda(alpha, lambda));
  if (X_std.rows() == 0) return absl::InvalidArgumentError("objective: no rows");
  if (W.cols() != X_std.cols() || b.size() != W.rows() || W.rows() < 1) {
    return absl::InvalidArgumentError(absl::StrCat("objective: X is ", X_std.rows(), "x",
                                                   X_std.cols(), ", W is ", W.rows(), "x",
                                                   W.cols(), ", b has ", b.size()));
  }
  RETURN_IF_ERROR(CheckLabels(X_std, y, static_cast<int>(W.rows()), "objective"));
  RETURN_IF_ERROR(util::CheckFinite(X_std, "X"));
  return ObjectiveUnchecked(X_std, y, W, b, lambda, alpha);
}

absl::StatusOr<double> OptimalityViolation(const Eigen::MatrixXd& X_std,
                                           const std::vector<int>& y, const Eigen::MatrixXd& W,
                                           const Eigen::VectorXd& b, double lambda,
                                           double alpha) {
  ASSIGN_OR_RETURN(double obj, ElasticNetObjective(X_std, y, W, b, lambda, alpha));
  (void)obj;
  const int k = static_cast<int>(W.rows());
  Eigen::MatrixXd S = X_std * W.transpose();
  S.rowwise() += b.transpose();
  SoftmaxRows(S);
  S -= OneHot(y, k);
  const double inv_n = 1.0 / static_cast<double>(X_std.rows());
  const Eigen::MatrixXd Gw = S.transpose() * X_std * inv_n;
  const Eigen::VectorXd Gb = S.colwise().sum().transpose() * inv_n;
  double worst = Gb.cwiseAbs().maxCoeff();
  for (Eigen::Index c = 0; c < W.cols(); ++c) {
    for (Eigen::Index r = 0; r < W.rows(); ++r) {
      const double w = W(r, c);
      const double g = Gw(r, c) + lambda * (1.0 - alpha) * w;
      const double v = (w != 0.0) ? std::abs(g + lambda * alpha * (w > 0 ? 1.0 : -1.0))
                                  : std::max(0.0, std::abs(g) - lambda * alpha);
      worst = std::max(worst, v);
    }
  }
  return worst;
}

absl::StatusOr<SparseLinearModel> FitAtLambda(const LabeledData& train, int num_classes,
                                              double lambda, const SagaOptions& options,
                                              FitInfo* info) {
  RETURN_IF_ERROR(CheckSagaOptions(options));
  RETURN_IF_ERROR(CheckAlphaLambda(options.alpha, lambda));
  ASSIGN_OR_RETURN(const int k, CheckTrain(train, num_classes));
  SparseLinearModel model;
  ASSIGN_OR_RETURN(model.standardizer, Standardizer::Fit(train.X));
  ASSIGN_OR_RETURN(Eigen::MatrixXd Xs, model.standardizer.Transform(train.X));
  const Eigen::MatrixXd Y1h = OneHot(train.y, k);
  model.weight = Eigen::MatrixXd::Zero(k, Xs.cols());
  model.bias = Eigen::VectorXd::Zero(k);
  SagaState state = InitialState(Xs, Y1h, model.weight, model.bias);
  std::mt19937_64 rng(options.seed);
  ASSIGN_OR_RETURN(FitInfo fi, RunSaga(Xs, train.y, Y1h, lambda, options.learning_rate, options,
                                       model.weight, model.bias, state, rng));
  if (info != nullptr) *info = fi;
  return model;
}

SparseLinearModel RegularizationPath::ModelAt(size_t i) const {
  SparseLinearModel m;
  m.standardizer = standardizer;
  m.weight = points.at(i).weight;
  m.bias = points.at(i).bias;
  return m;
}

// Long by design: the regularisation path of glm-saga (REFERENCES.md) in its reference order.
absl::StatusOr<RegularizationPath> FitPath(const LabeledData& train, int num_classes,
                                           const PathOptions& options,
                                           const LabeledData* validation) {
  RETURN_IF_ERROR(CheckSagaOptions(options.saga));
  if (options.num_lambdas < 1) {
    return absl::InvalidArgumentError(
        absl::StrCat("num_lambdas must be >= 1, got ", options.num_lambdas));
  }
  if (!(options.epsilon > 0.0 && options.epsilon <= 1.0)) {
    return absl::InvalidArgumentError(
        absl::StrCat("epsilon must be in (0, 1], got ", options.epsilon));
  }
  if (!(options.lr_decay_factor >= 1.0)) {
    return absl::InvalidArgumentError(
        absl::StrCat("lr_decay_factor must be >= 1, got ", options.lr_decay_factor));
  }
  ASSIGN_OR_RETURN(const int k, CheckTrain(train, num_classes));
  RegularizationPath path;
  ASSIGN_OR_RETURN(path.standardizer, Standardizer::Fit(train.X));
  ASSIGN_OR_RETURN(Eigen::MatrixXd Xs, path.standardizer.Transform(train.X));
  // Validate the mapping once, before any work.
  RETURN_IF_ERROR(
      ComputeSparsityStats(Eigen::MatrixXd::Zero(k, Xs.cols()), options.zero_threshold,
                           options.concepts_per_frame)
          .status());

  Eigen::MatrixXd Xv;
  if (validation != nullptr) {
    if (validation->X.rows() == 0) return absl::InvalidArgumentError("validation set is empty");
    RETURN_IF_ERROR(CheckLabels(validation->X, validation->y, k, "validation set"));
    ASSIGN_OR_RETURN(Xv, path.standardizer.Transform(validation->X));
  }

  ASSIGN_OR_RETURN(path.lambda_max, LambdaMax(Xs, train.y, k, options.saga.alpha));
  if (!(path.lambda_max > 0.0)) {
    return absl::FailedPreconditionError(
        "lambda_max is 0: no standardised feature correlates with the labels (all columns "
        "constant or a single class present)");
  }
  const int kl = options.num_lambdas;
  Eigen::VectorXd lams = LogSpace(path.lambda_max, options.epsilon * path.lambda_max, kl);
  Eigen::VectorXd lrs = LogSpace(options.saga.learning_rate,
                                 options.saga.learning_rate / options.lr_decay_factor, kl);
  if (options.append_zero_lambda) {
    lams.conservativeResize(kl + 1);
    lrs.conservativeResize(kl + 1);
    lams(kl) = 0.0;
    lrs(kl) = lrs(kl - 1);
  }

  const Eigen::MatrixXd Y1h = OneHot(train.y, k);
  // Start at the exact solution for λ_max (W = 0, b = log priors), with the
  // SAGA table exact there; later points warm-start from their predecessor.
  Eigen::MatrixXd W = Eigen::MatrixXd::Zero(k, Xs.cols());
  Eigen::VectorXd b = LogPriorBias(train.y, k);
  SagaState state = InitialState(Xs, Y1h, W, b);
  std::mt19937_64 rng(options.saga.seed);
  const int total = static_cast<int>(lams.size());
  for (int i = 0; i < total; ++i) {
    PathPoint pt;
    pt.lambda = lams(i);
    pt.learning_rate = lrs(i);
    if (i == 0) {
      // Closed form: no solver run needed (and SAGA noise could leave the
      // boundary coordinate, whose gradient equals λα exactly, slightly off 0).
      pt.fit.epochs = 0;
      pt.fit.converged = true;
      pt.fit.objective = ObjectiveUnchecked(Xs, train.y, W, b, pt.lambda, options.saga.alpha);
    } else {
      ASSIGN_OR_RETURN(pt.fit,
                       RunSaga(Xs, train.y, Y1h, pt.lambda, pt.learning_rate, options.saga, W,
                               b, state, rng));
    }
    pt.weight = W;
    pt.bias = b;
    pt.train_loss = pt.fit.objective;
    pt.train_accuracy = AccuracyUnchecked(Xs, train.y, W, b);
    if (validation != nullptr) {
      pt.has_validation = true;
      pt.val_loss = ObjectiveUnchecked(Xv, validation->y, W, b, pt.lambda, options.saga.alpha);
      pt.val_accuracy = AccuracyUnchecked(Xv, validation->y, W, b);
    }
    ASSIGN_OR_RETURN(pt.stats,
                     ComputeSparsityStats(W, options.zero_threshold, options.concepts_per_frame));
    path.points.push_back(std::move(pt));
    if (options.on_point) options.on_point(path.points.back(), i, total);
  }
  return path;
}

absl::StatusOr<size_t> SelectSparsestWithinTolerance(const RegularizationPath& path,
                                                     double max_accuracy_drop) {
  if (path.points.empty()) return absl::InvalidArgumentError("path has no points");
  if (!(max_accuracy_drop >= 0.0)) {
    return absl::InvalidArgumentError(
        absl::StrCat("max_accuracy_drop must be >= 0 (a fraction), got ", max_accuracy_drop));
  }
  double best = -1.0;
  for (const PathPoint& p : path.points) {
    if (!p.has_validation || !std::isfinite(p.val_accuracy)) {
      return absl::FailedPreconditionError(
          "path has no validation accuracy; pass a validation set to FitPath");
    }
    best = std::max(best, p.val_accuracy);
  }
  // Small slack so that "within 6 points" includes exactly 6 points.
  const double floor = best - max_accuracy_drop - 1e-12;
  size_t chosen = path.points.size();
  for (size_t i = 0; i < path.points.size(); ++i) {
    const PathPoint& p = path.points[i];
    if (p.val_accuracy < floor) continue;
    if (chosen == path.points.size()) {
      chosen = i;
      continue;
    }
    const PathPoint& c = path.points[chosen];
    if (p.stats.nonzero_weights < c.stats.nonzero_weights ||
        (p.stats.nonzero_weights == c.stats.nonzero_weights && p.val_accuracy > c.val_accuracy)) {
      chosen = i;  // earlier (larger λ) wins remaining ties by iteration order.
    }
  }
  return chosen;
}

absl::StatusOr<SparsityStats> ComputeSparsityStats(const Eigen::MatrixXd& weight,
                                                   double zero_threshold,
                                                   int concepts_per_frame) {
  if (weight.rows() < 1 || weight.cols() < 1) {
    return absl::InvalidArgumentError(
        absl::StrCat("weight matrix is ", weight.rows(), "x", weight.cols()));
  }
  if (!(zero_threshold >= 0.0)) {
    return absl::InvalidArgumentError(
        absl::StrCat("zero_threshold must be >= 0, got ", zero_threshold));
  }
  if (concepts_per_frame < 0 ||
      (concepts_per_frame > 0 && weight.cols() % concepts_per_frame != 0)) {
    return absl::InvalidArgumentError(
        absl::StrCat("concepts_per_frame = ", concepts_per_frame,
                     " must be 0 or divide the number of features ", weight.cols()));
  }
  const Eigen::Index m = concepts_per_frame > 0 ? concepts_per_frame : weight.cols();
  std::vector<bool> used(m, false);
  SparsityStats s;
  for (Eigen::Index c = 0; c < weight.cols(); ++c) {
    for (Eigen::Index r = 0; r < weight.rows(); ++r) {
      if (std::abs(weight(r, c)) > zero_threshold) {
        ++s.nonzero_weights;
        used[c % m] = true;
      }
    }
  }
  s.used_concepts = static_cast<int>(std::count(used.begin(), used.end(), true));
  s.concepts_per_class = static_cast<double>(s.nonzero_weights) / static_cast<double>(weight.rows());
  return s;
}

absl::StatusOr<double> Accuracy(const SparseLinearModel& model, const LabeledData& data) {
  if (data.X.rows() == 0) return absl::InvalidArgumentError("accuracy of an empty set");
  RETURN_IF_ERROR(CheckLabels(data.X, data.y, model.num_classes(), "accuracy"));
  ASSIGN_OR_RETURN(std::vector<int> pred, model.Predict(data.X));
  int correct = 0;
  for (size_t i = 0; i < pred.size(); ++i) correct += pred[i] == data.y[i] ? 1 : 0;
  return static_cast<double>(correct) / static_cast<double>(pred.size());
}

}  // namespace concepttree::linear
