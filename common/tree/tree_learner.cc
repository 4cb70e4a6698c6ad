#include "common/tree/tree_learner.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <map>
#include <random>

#include "absl/strings/str_cat.h"

// This file reproduces scikit-learn 1.2.1's floating-point order on purpose; keep the
// expressions as they are (no reassociation, no reciprocal multiplication, no FMA —
// the build compiles it with -ffp-contract=off).

namespace concepttree::tree {
namespace {

constexpr uint32_t kRandRMax = 0x7FFFFFFF;
constexpr float kFeatureThreshold = 1e-7f;  // sklearn's FEATURE_THRESHOLD is float32
constexpr double kEpsilon = std::numeric_limits<double>::epsilon();
constexpr double kInf = std::numeric_limits<double>::infinity();

// sklearn's _utils.our_rand_r / rand_int.
inline uint32_t OurRandR(uint32_t* seed) {
  if (*seed == 0) *seed = 1;
  *seed ^= static_cast<uint32_t>(*seed << 13);
  *seed ^= static_cast<uint32_t>(*seed >> 17);
  *seed ^= static_cast<uint32_t>(*seed << 5);
  return *seed % (kRandRMax + 1u);
}
inline int64_t RandInt(int64_t low, int64_t high, uint32_t* state) {
  return low + static_cast<int64_t>(OurRandR(state)) % (high - low);
}

// sklearn's _utils.log: log base 2 computed as ln(x) / ln(2).
inline double Log2Sk(double x) { return std::log(x) / std::log(2.0); }

// A sample inside a node and its value for the feature being sorted. sklearn keeps two
// parallel arrays (Xf, samples) and swaps both together; one array of pairs gives the
// same permutation with one memory stream.
struct Item {
  float x;
  int32_t s;
};

inline void Swap(Item* a, int64_t i, int64_t j) { std::swap(a[i], a[j]); }

inline float Median3(const Item* a, int64_t n) {
  const float x = a[0].x, y = a[n / 2].x, z = a[n - 1].x;
  if (x < y) {
    if (y < z) return y;
    if (x < z) return z;
    return x;
  }
  if (y < z) {
    if (x < z) return x;
    return z;
  }
  return y;
}

void SiftDown(Item* a, int64_t start, int64_t end) {
  int64_t root = start;
  while (true) {
    const int64_t child = root * 2 + 1;
    int64_t maxind = root;
    if (child < end && a[maxind].x < a[child].x) maxind = child;
    if (child + 1 < end && a[maxind].x < a[child + 1].x) maxind = child + 1;
    if (maxind == root) break;
    Swap(a, root, maxind);
    root = maxind;
  }
}

void HeapSort(Item* a, int64_t n) {
  int64_t start = (n - 2) / 2;
  const int64_t end = n;
  while (true) {
    SiftDown(a, start, end);
    if (start == 0) break;
    --start;
  }
  for (int64_t e = n - 1; e > 0; --e) {
    Swap(a, 0, e);
    SiftDown(a, 0, e);
  }
}

void IntroSort(Item* a, int64_t n, int maxd) {
  while (n > 1) {
    if (maxd <= 0) {
      HeapSort(a, n);
      return;
    }
    --maxd;
    const float pivot = Median3(a, n);
    int64_t i = 0, l = 0, r = n;
    while (i < r) {
      if (a[i].x < pivot) {
        Swap(a, i, l);
        ++i;
        ++l;
      } else if (a[i].x > pivot) {
        --r;
        Swap(a, i, r);
      } else {
        ++i;
      }
    }
    IntroSort(a, l, maxd);
    a += r;
    n -= r;
  }
}

void SortNode(Item* a, int64_t n) {
  if (n == 0) return;
  const int maxd = 2 * static_cast<int>(Log2Sk(static_cast<double>(n)));
  IntroSort(a, n, maxd);
}

// sklearn's ClassificationCriterion (single output) with Entropy or Gini impurity.
template <Criterion kCrit>
class ClassCriterion {
 public:
  ClassCriterion(int num_classes, const int32_t* y, const double* class_w, double weighted_n_samples)
      : k_(num_classes),
        y_(y),
        w_(class_w),
        weighted_n_samples_(weighted_n_samples),
        sum_total_(num_classes),
        sum_left_(num_classes),
        sum_right_(num_classes) {}

  void Init(const Item* items, int64_t start, int64_t end) {
    items_ = items;
    start_ = start;
    end_ = end;
    weighted_n_node_samples_ = 0.0;
    std::fill(sum_total_.begin(), sum_total_.end(), 0.0);
    for (int64_t p = start; p < end; ++p) {
      const int c = y_[items[p].s];
      sum_total_[c] += w_[c];
      weighted_n_node_samples_ += w_[c];
    }
    Reset();
  }

  void Reset() {
    pos_ = start_;
    weighted_n_left_ = 0.0;
    weighted_n_right_ = weighted_n_node_samples_;
    std::fill(sum_left_.begin(), sum_left_.end(), 0.0);
    std::copy(sum_total_.begin(), sum_total_.end(), sum_right_.begin());
  }

  void ReverseReset() {
    pos_ = end_;
    weighted_n_left_ = weighted_n_node_samples_;
    weighted_n_right_ = 0.0;
    std::fill(sum_right_.begin(), sum_right_.end(), 0.0);
    std::copy(sum_total_.begin(), sum_total_.end(), sum_left_.begin());
  }

  // Moves the split position to new_pos, from whichever side is nearer (as sklearn).
  void Update(int64_t new_pos) {
    double* sl = sum_left_.data();
    if ((new_pos - pos_) <= (end_ - new_pos)) {
      for (int64_t p = pos_; p < new_pos; ++p) {
        const int c = y_[items_[p].s];
        sl[c] += w_[c];
        weighted_n_left_ += w_[c];
      }
    } else {
      ReverseReset();
      for (int64_t p = end_ - 1; p > new_pos - 1; --p) {
        const int c = y_[items_[p].s];
        sl[c] -= w_[c];
        weighted_n_left_ -= w_[c];
      }
    }
    weighted_n_right_ = weighted_n_node_samples_ - weighted_n_left_;
    for (int c = 0; c < k_; ++c) sum_right_[c] = sum_total_[c] - sl[c];
    pos_ = new_pos;
  }

  double NodeImpurity() const {
    if constexpr (kCrit == Criterion::kEntropy) {
      double entropy = 0.0;
      for (int c = 0; c < k_; ++c) {
        double count = sum_total_[c];
        if (count > 0.0) {
          count /= weighted_n_node_samples_;
          entropy -= count * Log2Sk(count);
        }
      }
      return entropy;
    } else {
      double sq = 0.0;
      for (int c = 0; c < k_; ++c) sq += sum_total_[c] * sum_total_[c];
      return 1.0 - sq / (weighted_n_node_samples_ * weighted_n_node_samples_);
    }
  }

  void ChildrenImpurity(double* left, double* right) const {
    if constexpr (kCrit == Criterion::kEntropy) {
      double el = 0.0, er = 0.0;
      for (int c = 0; c < k_; ++c) {
        double count = sum_left_[c];
        if (count > 0.0) {
          count /= weighted_n_left_;
          el -= count * Log2Sk(count);
        }
        count = sum_right_[c];
        if (count > 0.0) {
          count /= weighted_n_right_;
          er -= count * Log2Sk(count);
        }
      }
      *left = el;
      *right = er;
    } else {
      double sql = 0.0, sqr = 0.0;
      for (int c = 0; c < k_; ++c) {
        sql += sum_left_[c] * sum_left_[c];
        sqr += sum_right_[c] * sum_right_[c];
      }
      *left = 1.0 - sql / (weighted_n_left_ * weighted_n_left_);
      *right = 1.0 - sqr / (weighted_n_right_ * weighted_n_right_);
    }
  }

  double ProxyImprovement() const {
    double il, ir;
    ChildrenImpurity(&il, &ir);
    return -weighted_n_right_ * ir - weighted_n_left_ * il;
  }

  double ImpurityImprovement(double parent, double il, double ir) const {
    return (weighted_n_node_samples_ / weighted_n_samples_) *
           (parent - (weighted_n_right_ / weighted_n_node_samples_ * ir) -
            (weighted_n_left_ / weighted_n_node_samples_ * il));
  }

  double weighted_n_node_samples() const { return weighted_n_node_samples_; }
  const std::vector<double>& sum_total() const { return sum_total_; }

 private:
  int k_;
  const int32_t* y_;
  const double* w_;
  double weighted_n_samples_;
  std::vector<double> sum_total_, sum_left_, sum_right_;
  const Item* items_ = nullptr;
  int64_t start_ = 0, end_ = 0, pos_ = 0;
  double weighted_n_node_samples_ = 0, weighted_n_left_ = 0, weighted_n_right_ = 0;
};

struct SplitRecord {
  int feature = 0;
  int64_t pos = 0;
  double threshold = 0;
  double improvement = -kInf;
  double impurity_left = kInf;
  double impurity_right = kInf;
};

struct StackRecord {
  int64_t start, end;
  int depth;
  int parent;
  bool is_left;
  double impurity;
  int64_t n_constant_features;
};

template <Criterion kCrit>
class Builder {
 public:
  Builder(const TreeOptions& opt, int64_t n, int m, int k, std::vector<float> xc, std::vector<int32_t> y,
          std::vector<double> class_w, double weighted_n_samples)
      : opt_(opt),
        n_(n),
        m_(m),
        k_(k),
        xc_(std::move(xc)),
        y_(std::move(y)),
        w_(std::move(class_w)),
        crit_(k, y_.data(), w_.data(), weighted_n_samples) {}

  void Build(TreeModel* tree) {
    rand_state_ = SklearnSplitterSeed(opt_.random_state);
    items_.resize(n_);
    for (int64_t i = 0; i < n_; ++i) items_[i] = {0.0f, static_cast<int32_t>(i)};
    features_.resize(m_);
    for (int f = 0; f < m_; ++f) features_[f] = f;
    constant_features_.assign(m_, 0);

    const int max_depth = opt_.max_depth <= 0 ? std::numeric_limits<int32_t>::max() : opt_.max_depth;
    const int64_t min_samples_split = std::max<int64_t>(opt_.min_samples_split, 2 * opt_.min_samples_leaf);
    std::vector<StackRecord> stack;
    stack.push_back({0, n_, 0, -1, false, kInf, 0});
    bool first = true;
    while (!stack.empty()) {
      StackRecord rec = stack.back();
      stack.pop_back();
      const int64_t n_node = rec.end - rec.start;
      crit_.Init(items_.data(), rec.start, rec.end);
      const double weighted_n_node = crit_.weighted_n_node_samples();
      bool is_leaf = rec.depth >= max_depth || n_node < min_samples_split || n_node < 2 * opt_.min_samples_leaf;
      double impurity = rec.impurity;
      if (first) {
        impurity = crit_.NodeImpurity();
        first = false;
      }
      is_leaf = is_leaf || impurity <= kEpsilon;
      SplitRecord split;
      int64_t n_constant = rec.n_constant_features;
      if (!is_leaf) {
        split = NodeSplit(rec.start, rec.end, impurity, &n_constant);
        is_leaf = split.pos >= rec.end || split.improvement + kEpsilon < 0.0;
      }
      const int id = AddNode(tree, rec.parent, rec.is_left, is_leaf, split, impurity, n_node, weighted_n_node);
      const auto& st = crit_.sum_total();
      tree->value.insert(tree->value.end(), st.begin(), st.end());
      if (!is_leaf) {
        stack.push_back({split.pos, rec.end, rec.depth + 1, id, false, split.impurity_right, n_constant});
        stack.push_back({rec.start, split.pos, rec.depth + 1, id, true, split.impurity_left, n_constant});
      }
    }
  }

 private:
  int AddNode(TreeModel* t, int parent, bool is_left, bool is_leaf, const SplitRecord& s, double impurity,
              int64_t n_node, double weighted_n_node) {
    const int id = t->num_nodes();
    if (parent >= 0) (is_left ? t->children_left : t->children_right)[parent] = id;
    t->children_left.push_back(kLeaf);
    t->children_right.push_back(kLeaf);
    t->feature.push_back(is_leaf ? kUndefinedFeature : s.feature);
    t->threshold.push_back(is_leaf ? static_cast<double>(kUndefinedFeature) : s.threshold);
    t->impurity.push_back(impurity);
    t->n_node_samples.push_back(n_node);
    t->weighted_n_node_samples.push_back(weighted_n_node);
    return id;
  }

  // sklearn's BestSplitter.node_split (dense, no missing values).
  SplitRecord NodeSplit(int64_t start, int64_t end, double impurity, int64_t* n_constant_features) {
    Item* items = items_.data();
    int* features = features_.data();
    SplitRecord best;
    best.pos = end;
    double best_proxy = -kInf;

    int64_t f_i = m_;
    int64_t n_visited = 0, n_found_constants = 0, n_drawn_constants = 0;
    const int64_t n_known_constants = *n_constant_features;
    int64_t n_total_constants = n_known_constants;
    const int64_t max_features = m_;
    const int64_t min_leaf = opt_.min_samples_leaf;

    while (f_i > n_total_constants &&
           (n_visited < max_features || n_visited <= n_found_constants + n_drawn_constants)) {
      ++n_visited;
      int64_t f_j = RandInt(n_drawn_constants, f_i - n_found_constants, &rand_state_);
      if (f_j < n_known_constants) {
        std::swap(features[n_drawn_constants], features[f_j]);
        ++n_drawn_constants;
        continue;
      }
      f_j += n_found_constants;
      const int feat = features[f_j];
      const float* col = &xc_[static_cast<size_t>(feat) * n_];
      for (int64_t p = start; p < end; ++p) items[p].x = col[items[p].s];
      SortNode(items + start, end - start);

      if (items[end - 1].x <= items[start].x + kFeatureThreshold) {
        std::swap(features[f_j], features[n_total_constants]);
        ++n_found_constants;
        ++n_total_constants;
        continue;
      }
      --f_i;
      std::swap(features[f_i], features[f_j]);

      crit_.Reset();
      int64_t p = start;
      while (p < end) {
        while (p + 1 < end && items[p + 1].x <= items[p].x + kFeatureThreshold) ++p;
        ++p;
        if (p >= end) continue;
        if ((p - start) < min_leaf || (end - p) < min_leaf) continue;
        crit_.Update(p);
        const double proxy = crit_.ProxyImprovement();
        if (proxy > best_proxy) {
          best_proxy = proxy;
          double thr = items[p - 1].x / 2.0 + items[p].x / 2.0;
          if (thr == items[p].x || thr == kInf || thr == -kInf) thr = items[p - 1].x;
          best.feature = feat;
          best.pos = p;
          best.threshold = thr;
        }
      }
    }

    if (best.pos < end) {
      const float* col = &xc_[static_cast<size_t>(best.feature) * n_];
      int64_t partition_end = end;
      int64_t p = start;
      while (p < partition_end) {
        if (col[items[p].s] <= best.threshold) {
          ++p;
        } else {
          --partition_end;
          std::swap(items[p], items[partition_end]);
        }
      }
      crit_.Reset();
      crit_.Update(best.pos);
      crit_.ChildrenImpurity(&best.impurity_left, &best.impurity_right);
      best.improvement = crit_.ImpurityImprovement(impurity, best.impurity_left, best.impurity_right);
    }

    std::memcpy(features, constant_features_.data(), sizeof(int) * n_known_constants);
    std::memcpy(constant_features_.data() + n_known_constants, features + n_known_constants,
                sizeof(int) * n_found_constants);
    *n_constant_features = n_total_constants;
    return best;
  }

  const TreeOptions& opt_;
  int64_t n_;
  int m_;
  int k_;
  std::vector<float> xc_;  // column-major float32 copy of X
  std::vector<int32_t> y_;
  std::vector<double> w_;  // per-class sample weight
  ClassCriterion<kCrit> crit_;
  std::vector<Item> items_;
  std::vector<int> features_, constant_features_;
  uint32_t rand_state_ = 0;
};

}  // namespace

uint32_t SklearnSplitterSeed(uint32_t random_state) {
  // numpy's legacy RandomState seeds MT19937 with init_genrand(seed) and draws bounded
  // integers by masked rejection: mask 0x7FFFFFFF, reject values above 0x7FFFFFFE.
  std::mt19937 mt(random_state);
  while (true) {
    const uint32_t v = static_cast<uint32_t>(mt()) & 0x7FFFFFFFu;
    if (v <= 0x7FFFFFFEu) return v;
  }
}

absl::StatusOr<TreeModel> FitDecisionTree(const TrainingSet& data, const TreeOptions& options) {
  const int64_t n = data.num_rows();
  const int m = data.num_features();
  if (n == 0) return absl::InvalidArgumentError("training set has no rows");
  if (m == 0) return absl::InvalidArgumentError("training set has no feature columns");
  if (static_cast<int64_t>(data.values.size()) != n * m)
    return absl::InvalidArgumentError(absl::StrCat("training set has ", data.values.size(), " values; expected ",
                                                   n, " rows x ", m, " features = ", n * m));
  if (n > std::numeric_limits<int32_t>::max())
    return absl::InvalidArgumentError(absl::StrCat("training set has ", n, " rows; at most 2^31-1 supported"));
  if (options.min_samples_leaf < 1)
    return absl::InvalidArgumentError(absl::StrCat("min_samples_leaf must be >= 1, got ", options.min_samples_leaf));
  if (options.min_samples_split < 2)
    return absl::InvalidArgumentError(
        absl::StrCat("min_samples_split must be >= 2, got ", options.min_samples_split));

  // Column-major float32 copy; sklearn rejects NaN / inf (also after float32 rounding).
  std::vector<float> xc(static_cast<size_t>(n) * m);
  for (int64_t i = 0; i < n; ++i) {
    for (int f = 0; f < m; ++f) {
      const double v = data.values[static_cast<size_t>(i) * m + f];
      const float x = static_cast<float>(v);
      if (!std::isfinite(x))
        return absl::InvalidArgumentError(absl::StrCat("row ", i, ", feature '", data.feature_names[f], "': value ",
                                                       v, " is not a finite float32"));
      xc[static_cast<size_t>(f) * n + i] = x;
    }
  }

  // Classes sorted as numpy.unique sorts strings (code point order == UTF-8 byte order).
  std::map<std::string, int> class_index;
  for (const auto& l : data.labels) class_index.emplace(l, 0);
  TreeModel tree;
  for (auto& [name, idx] : class_index) {
    idx = static_cast<int>(tree.classes.size());
    tree.classes.push_back(name);
  }
  const int k = tree.num_classes();
  std::vector<int32_t> y(n);
  std::vector<int64_t> counts(k, 0);
  for (int64_t i = 0; i < n; ++i) {
    y[i] = class_index[data.labels[i]];
    ++counts[y[i]];
  }
  std::vector<double> w(k, 1.0);
  double weighted_n_samples = 0.0;
  if (options.class_weight == ClassWeight::kBalanced) {
    // compute_class_weight("balanced"): n / (K * bincount(y)), in float64.
    for (int c = 0; c < k; ++c)
      w[c] = static_cast<double>(n) / (static_cast<double>(k) * static_cast<double>(counts[c]));
    for (int64_t i = 0; i < n; ++i) weighted_n_samples += w[y[i]];
  } else {
    for (int64_t i = 0; i < n; ++i) weighted_n_samples += 1.0;
  }
  tree.feature_names = data.feature_names;

  if (options.criterion == Criterion::kEntropy) {
    Builder<Criterion::kEntropy> b(options, n, m, k, std::move(xc), std::move(y), std::move(w), weighted_n_samples);
    b.Build(&tree);
  } else {
    Builder<Criterion::kGini> b(options, n, m, k, std::move(xc), std::move(y), std::move(w), weighted_n_samples);
    b.Build(&tree);
  }
  return tree;
}

std::string CriterionName(Criterion c) { return c == Criterion::kEntropy ? "entropy" : "gini"; }
std::string ClassWeightName(ClassWeight w) { return w == ClassWeight::kBalanced ? "balanced" : "none"; }

absl::StatusOr<Criterion> ParseCriterion(std::string_view s) {
  if (s == "entropy") return Criterion::kEntropy;
  if (s == "gini") return Criterion::kGini;
  return absl::InvalidArgumentError(absl::StrCat("unknown criterion '", std::string(s), "' (expected entropy or gini)"));
}

absl::StatusOr<ClassWeight> ParseClassWeight(std::string_view s) {
  if (s == "balanced") return ClassWeight::kBalanced;
  if (s == "none" || s == "None") return ClassWeight::kNone;
  return absl::InvalidArgumentError(absl::StrCat("unknown class weight '", std::string(s), "' (expected balanced or none)"));
}

}  // namespace concepttree::tree
