#include "common/concept/dense_kernels.h"

#include <cmath>
#include <random>
#include <span>
#include <string>
#include <vector>

#include "gtest/gtest.h"

namespace concepttree::concept_layer::kernels {
namespace {

struct Case {
  int n_total, d, m, picked;
  size_t ld;
};

struct Data {
  std::vector<float> x, w, dz;
  std::vector<int> rows;
};

Data Make(const Case& c, uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<float> u(-1.0f, 1.0f);
  Data data;
  data.x.resize(c.n_total * c.ld);
  for (float& v : data.x) v = u(rng);
  data.w.resize(static_cast<size_t>(c.m) * c.d);
  for (float& v : data.w) v = u(rng);
  data.dz.resize(static_cast<size_t>(c.picked) * c.m);
  for (float& v : data.dz) v = u(rng);
  for (int r = 0; r < c.picked; ++r) data.rows.push_back(static_cast<int>(rng() % c.n_total));  // repeats allowed
  return data;
}

// Reference in double: Z[r][k] = Σ_j X[rows[r]][j] W[k][j], G[k][j] = Σ_r dZ[r][k] X[rows[r]][j],
// with the bound on each entry's float32 error: Σ |terms| · 2⁻²⁰ (float32's 2⁻²⁴ times the
// few thousand additions of a chunked sum, generously).
struct Reference {
  std::vector<double> z, z_bound, g, g_bound;
};

Reference Compute(const Case& c, const Data& data) {
  Reference ref;
  ref.z.assign(c.picked * c.m, 0.0);
  ref.z_bound = ref.z;
  ref.g.assign(static_cast<size_t>(c.m) * c.d, 0.0);
  ref.g_bound = ref.g;
  for (int r = 0; r < c.picked; ++r) {
    const float* xr = data.x.data() + data.rows[r] * c.ld;
    for (int k = 0; k < c.m; ++k) {
      for (int j = 0; j < c.d; ++j) {
        const double t = static_cast<double>(xr[j]) * data.w[k * c.d + j];
        ref.z[r * c.m + k] += t;
        ref.z_bound[r * c.m + k] += std::abs(t);
        const double s = static_cast<double>(data.dz[r * c.m + k]) * xr[j];
        ref.g[k * c.d + j] += s;
        ref.g_bound[k * c.d + j] += std::abs(s);
      }
    }
  }
  for (double& b : ref.z_bound) b *= 0x1p-20;
  for (double& b : ref.g_bound) b *= 0x1p-20;
  return ref;
}

void ExpectClose(const std::vector<float>& got, const std::vector<double>& want, const std::vector<double>& bound,
                 const std::string& what) {
  ASSERT_EQ(got.size(), want.size()) << what;
  for (size_t i = 0; i < got.size(); ++i)
    ASSERT_LE(std::abs(got[i] - want[i]), bound[i] + 1e-30) << what << " entry " << i;
}

// Sizes around the 8-lane vectors, the 4-concept and 4-row blocks and the 2048-column chunks.
const std::vector<Case>& Cases() {
  static const std::vector<Case> cases = {
      {5, 1, 1, 1, 1},       {7, 13, 3, 5, 16},     {9, 64, 4, 9, 64},     {11, 257, 5, 7, 260},
      {20, 2049, 7, 13, 2049}, {30, 4100, 12, 31, 4104}, {3, 2048, 13, 4, 2048}, {6, 8, 9, 0, 8},
  };
  return cases;
}

using ForwardFn = void (*)(const float*, size_t, const int*, size_t, const float*, int, int, float*);
using BackwardFn = void (*)(const float*, const int*, size_t, const float*, size_t, int, int, float*);

// Runs one implementation on every case, checks it against the reference and returns its
// outputs, case after case, for comparisons between implementations.
std::vector<std::vector<float>> CheckAgainstReference(ForwardFn forward, BackwardFn backward, const std::string& name) {
  std::vector<std::vector<float>> outputs;
  for (const Case& c : Cases()) {
    const Data data = Make(c, 11 + c.d);
    const Reference ref = Compute(c, data);
    std::vector<float> z(c.picked * c.m, -7.0f), g(static_cast<size_t>(c.m) * c.d, -7.0f);
    forward(data.x.data(), c.ld, data.rows.data(), data.rows.size(), data.w.data(), c.m, c.d, z.data());
    backward(data.dz.data(), data.rows.data(), data.rows.size(), data.x.data(), c.ld, c.m, c.d, g.data());
    const std::string what = name + " d=" + std::to_string(c.d) + " m=" + std::to_string(c.m);
    ExpectClose(z, ref.z, ref.z_bound, what + " forward");
    ExpectClose(g, ref.g, ref.g_bound, what + " backward");
    outputs.push_back(std::move(z));
    outputs.push_back(std::move(g));
  }
  return outputs;
}

// The public entry points, in the same shape.
void PublicForward(const float* x, size_t ld, const int* rows, size_t n, const float* w, int m, int d, float* z) {
  GatheredRowsTimesTransposed(x, ld, std::span<const int>(rows, n), w, m, d, z);
}
void PublicBackward(const float* dz, const int* rows, size_t n, const float* x, size_t ld, int m, int d, float* g) {
  TransposedTimesGatheredRows(dz, std::span<const int>(rows, n), x, ld, m, d, g);
}

TEST(DenseKernelsTest, PortableKernelsMatchADoubleReference) {
  CheckAgainstReference(internal::PortableForward, internal::PortableBackward, "portable");
}

TEST(DenseKernelsTest, Avx2KernelsMatchADoubleReferenceAndRunBehindThePublicEntryPoints) {
  if (!internal::Avx2Compiled() || !internal::CpuHasAvx2Fma()) GTEST_SKIP() << "no AVX2 + FMA here";
  EXPECT_STREQ(KernelIsa(), "avx2+fma");
  const auto avx2 = CheckAgainstReference(internal::Avx2Forward, internal::Avx2Backward, "avx2");
  EXPECT_EQ(CheckAgainstReference(PublicForward, PublicBackward, "public"), avx2);
}

}  // namespace
}  // namespace concepttree::concept_layer::kernels
