#include "common/concept/trainer.h"

#include <algorithm>
#include <chrono>
#include <limits>
#include <cmath>
#include <numeric>
#include <random>

#include "absl/strings/str_cat.h"
#include "common/concept/dense_kernels.h"
#include "common/util/random.h"
#include "common/util/status_macros.h"

namespace concepttree::concept_layer {
namespace {

// Stream ids mixed into the seed so the three random streams are independent.
constexpr uint64_t kLayerStream = 0x4c41594552ULL;    // "LAYER"
constexpr uint64_t kHeadStream = 0x48454144ULL;       // "HEAD"
constexpr uint64_t kShuffleStream = 0x53485546ULL;    // "SHUF"

uint64_t SplitMix64(uint64_t x) {
  x += 0x9e3779b97f4a7c15ULL;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ULL;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebULL;
  return x ^ (x >> 31);
}

std::mt19937_64 MakeRng(uint64_t seed, uint64_t stream) {
  return std::mt19937_64(SplitMix64(seed ^ SplitMix64(stream)));
}



void FillUniform(Eigen::MatrixXd& m, double bound, std::mt19937_64& rng) {
  for (Eigen::Index c = 0; c < m.cols(); ++c) {
    for (Eigen::Index r = 0; r < m.rows(); ++r) m(r, c) = (2.0 * util::Uniform01(rng) - 1.0) * bound;
  }
}


// torch.optim.Adam update for one parameter block.
template <typename T>
struct AdamSlot {
  T m, v;
  void Init(const T& like) {
    m = T::Zero(like.rows(), like.cols());
    v = T::Zero(like.rows(), like.cols());
  }
  void Step(T& param, const T& grad, double lr, double beta1, double beta2, double eps,
            double bias1, double bias2) {
    m = beta1 * m + (1.0 - beta1) * grad;
    v = beta2 * v + (1.0 - beta2) * grad.cwiseProduct(grad);
    const double step_size = lr / bias1;
    const double sqrt_bias2 = std::sqrt(bias2);
    param.array() -= step_size * m.array() / (v.array().sqrt() / sqrt_bias2 + eps);
  }
};

absl::Status ValidateOptions(const TrainOptions& o) {
  if (!(o.learning_rate > 0.0) || !std::isfinite(o.learning_rate)) {
    return absl::InvalidArgumentError(
        absl::StrCat("learning_rate must be finite and > 0, got ", o.learning_rate));
  }
  if (!(o.beta1 >= 0.0 && o.beta1 < 1.0) || !(o.beta2 >= 0.0 && o.beta2 < 1.0)) {
    return absl::InvalidArgumentError(
        absl::StrCat("Adam betas must be in [0,1), got ", o.beta1, ", ", o.beta2));
  }
  if (!(o.adam_epsilon > 0.0)) {
    return absl::InvalidArgumentError(
        absl::StrCat("adam_epsilon must be > 0, got ", o.adam_epsilon));
  }
  if (o.batch_size <= 0) {
    return absl::InvalidArgumentError(absl::StrCat("batch_size must be > 0, got ", o.batch_size));
  }
  if (o.steps < 0) return absl::InvalidArgumentError(absl::StrCat("steps must be >= 0, got ", o.steps));
  if (o.num_skills < 0) {
    return absl::InvalidArgumentError(absl::StrCat("num_skills must be >= 0, got ", o.num_skills));
  }
  if (!(o.weight_decay >= 0.0) || !std::isfinite(o.weight_decay))
    return absl::InvalidArgumentError(absl::StrCat("weight_decay must be finite and >= 0, got ", o.weight_decay));
  if (!(o.label_smoothing >= 0.0 && o.label_smoothing < 0.5))
    return absl::InvalidArgumentError(absl::StrCat("label_smoothing must be in [0, 0.5), got ", o.label_smoothing));
  if (o.progress_every <= 0) {
    return absl::InvalidArgumentError(
        absl::StrCat("progress_every must be > 0, got ", o.progress_every));
  }
  return absl::OkStatus();
}

}  // namespace

ConceptLayer InitialLayer(int input_dim, int num_concepts, uint64_t seed) {
  std::mt19937_64 rng = MakeRng(seed, kLayerStream);
  ConceptLayer layer;
  layer.W.resize(num_concepts, input_dim);
  FillUniform(layer.W, 1.0 / std::sqrt(static_cast<double>(std::max(input_dim, 1))), rng);
  layer.p = Eigen::VectorXd::Ones(num_concepts);
  layer.q = Eigen::VectorXd::Zero(num_concepts);
  return layer;
}

SkillHead InitialHead(int num_concepts, int num_skills, uint64_t seed) {
  std::mt19937_64 rng = MakeRng(seed, kHeadStream);
  const double bound = 1.0 / std::sqrt(static_cast<double>(std::max(num_concepts, 1)));
  SkillHead head;
  head.A.resize(num_skills, num_concepts);
  FillUniform(head.A, bound, rng);
  Eigen::MatrixXd b(num_skills, 1);
  FillUniform(b, bound, rng);
  head.b = b.col(0);
  return head;
}

// Long by design: the Adam loop of the concept layer and skill head (paper Eq. 1-3) kept together
// so its order of updates is visible.
absl::StatusOr<TrainResult> Train(const Eigen::MatrixXd& H, const Eigen::MatrixXd& Y,
                                  const std::vector<int>& skills, const TrainOptions& options) {
  RETURN_IF_ERROR(ValidateOptions(options));
  if (H.rows() == 0) return absl::InvalidArgumentError("no training samples (features has 0 rows)");
  if (Y.cols() == 0) return absl::InvalidArgumentError("concept labels have 0 columns (M = 0)");
  const int d = static_cast<int>(H.cols());
  const int m = static_cast<int>(Y.cols());

  int k = options.num_skills;
  if (k == 0) {
    k = skills.empty() ? 1 : *std::max_element(skills.begin(), skills.end()) + 1;
    if (k <= 0) k = 1;  // all ids negative: validation below reports it.
  }

  TrainResult result;
  result.layer = options.initial_layer.has_value() ? *options.initial_layer
                                                   : InitialLayer(d, m, options.seed);
  result.head = options.initial_head.has_value() ? *options.initial_head
                                                 : InitialHead(m, k, options.seed);
  if (result.layer.input_dim() != d || result.layer.num_concepts() != m) {
    return absl::InvalidArgumentError(absl::StrCat(
        "initial_layer is ", result.layer.num_concepts(), "x", result.layer.input_dim(),
        " but the data need M x d = ", m, "x", d));
  }
  if (result.head.num_concepts() != m || result.head.num_skills() != k) {
    return absl::InvalidArgumentError(absl::StrCat("initial_head is ", result.head.num_skills(),
                                                   "x", result.head.num_concepts(),
                                                   " but the data need K x M = ", k, "x", m));
  }
  const LossConfig config{options.lambda, options.bce_reduction};
  RETURN_IF_ERROR(ValidateTrainingInputs(result.layer, &result.head, H, Y, skills, config));

  const int n = static_cast<int>(H.rows());
  const int batch = std::min(options.batch_size, n);
  std::mt19937_64 shuffle_rng = MakeRng(options.seed, kShuffleStream);
  std::vector<int> order(n);
  std::iota(order.begin(), order.end(), 0);
  int cursor = n;  // forces a shuffle before the first batch.

  AdamSlot<Eigen::MatrixXd> aW, aA;
  AdamSlot<Eigen::VectorXd> ap, aq, ab;
  aW.Init(result.layer.W);
  ap.Init(result.layer.p);
  aq.Init(result.layer.q);
  aA.Init(result.head.A);
  ab.Init(result.head.b);

  // The two products with H run in float32 (as the paper's PyTorch layer does) on rows picked
  // from a row-major copy, so no minibatch is copied; the parameters and Adam stay in double.
  using RowMajorF = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
  const RowMajorF Hf = H.cast<float>();
  RowMajorF Wf(m, d), Gf(m, d), Zf(batch, m), dZf(batch, m);
  Eigen::MatrixXd Z, dZ, Yb;
  std::vector<int> sb;
  std::vector<int> idx;
  Gradients g;
  double bias1 = 1.0, bias2 = 1.0;
  const auto start = std::chrono::steady_clock::now();

  for (int step = 1; step <= options.steps; ++step) {
    if (options.cancel != nullptr && options.cancel->load(std::memory_order_relaxed)) {
      return absl::CancelledError(absl::StrCat("concept-layer training cancelled after step ",
                                               step - 1, " of ", options.steps));
    }
    if (cursor >= n) {
      util::Shuffle(order, shuffle_rng);
      cursor = 0;
    }
    const int take = std::min(batch, n - cursor);
    idx.assign(order.begin() + cursor, order.begin() + cursor + take);
    cursor += take;

    Yb = Y(idx, Eigen::all);
    if (options.label_smoothing > 0) Yb = (Yb.array() * (1.0 - options.label_smoothing) + 0.5 * options.label_smoothing).matrix();
    sb.clear();
    if (!skills.empty()) {
      sb.reserve(take);
      for (int i : idx) sb.push_back(skills[i]);
    }

    Wf = result.layer.W.cast<float>();
    kernels::GatheredRowsTimesTransposed(Hf.data(), d, idx, Wf.data(), m, d, Zf.data());
    Z = Zf.topRows(take).cast<double>();
    const LossParts parts = internal::LossFromLogits(result.layer, result.head, Z, Yb, sb, config, &g, &dZ);
    if (!std::isfinite(parts.loss)) {
      return absl::InternalError(absl::StrCat("loss became non-finite (", parts.loss,
                                              ") at step ", step, "; bce=", parts.bce,
                                              " ce=", parts.ce));
    }
    dZf.topRows(take) = dZ.cast<float>();
    kernels::TransposedTimesGatheredRows(dZf.data(), idx, Hf.data(), d, m, d, Gf.data());
    g.W = Gf.cast<double>();

    if (options.weight_decay > 0) g.W += options.weight_decay * result.layer.W;

    bias1 *= options.beta1;
    bias2 *= options.beta2;
    const double bc1 = 1.0 - bias1, bc2 = 1.0 - bias2;
    const double lr = options.learning_rate;
    aW.Step(result.layer.W, g.W, lr, options.beta1, options.beta2, options.adam_epsilon, bc1, bc2);
    ap.Step(result.layer.p, g.p, lr, options.beta1, options.beta2, options.adam_epsilon, bc1, bc2);
    aq.Step(result.layer.q, g.q, lr, options.beta1, options.beta2, options.adam_epsilon, bc1, bc2);
    aA.Step(result.head.A, g.A, lr, options.beta1, options.beta2, options.adam_epsilon, bc1, bc2);
    ab.Step(result.head.b, g.b, lr, options.beta1, options.beta2, options.adam_epsilon, bc1, bc2);

    result.steps = step;
    result.last = TrainProgress{step, options.steps, parts.loss, parts.bce, parts.ce};
    if (options.on_progress && (step % options.progress_every == 0 || step == options.steps)) {
      options.on_progress(result.last);
    }
  }
  result.seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  result.final_full =
      internal::LossAndGradientsUnchecked(result.layer, result.head, H, Y, skills, config, nullptr);
  return result;
}

absl::StatusOr<TrainResult> TrainWithTransform(const FeatureTransform& transform, const Eigen::MatrixXd& H,
                                               const Eigen::MatrixXd& Y, const std::vector<int>& skills,
                                               const TrainOptions& options) {
  if (transform.input_dim() != H.cols())
    return absl::InvalidArgumentError(absl::StrCat("the feature transform was fitted on ", transform.input_dim(),
                                                   "-d features but these are ", H.cols(), "-d"));
  if (options.initial_layer.has_value())
    return absl::InvalidArgumentError("TrainWithTransform does not take a warm-start layer");
  ASSIGN_OR_RETURN(TrainResult r, Train(transform.Apply(H), Y, skills, options));
  r.layer = transform.FoldIntoLayer(r.layer);
  return r;
}

}  // namespace concepttree::concept_layer
