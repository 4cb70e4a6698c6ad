#include "common/concept/dense_kernels.h"

#include <algorithm>

namespace concepttree::concept_layer::kernels {
namespace internal {

// Columns are taken in chunks so a chunk of W (or G) stays in cache across the rows. The AVX2
// unit uses the same chunks, partial sums and order; only its fused multiply-adds round less.
constexpr int kChunk = 4096;

void PortableForward(const float* x, size_t ld, const int* rows, size_t n, const float* w, int m, int d,
                     float* z) {
  std::fill(z, z + n * static_cast<size_t>(m), 0.0f);
  for (int j0 = 0; j0 < d; j0 += kChunk) {
    const int j1 = std::min(d, j0 + kChunk);
    for (size_t r = 0; r < n; ++r) {
      const float* xr = x + static_cast<size_t>(rows[r]) * ld;
      for (int c = 0; c < m; ++c) {
        const float* wc = w + static_cast<size_t>(c) * d;
        float s[8] = {0, 0, 0, 0, 0, 0, 0, 0};
        int j = j0;
        for (; j + 8 <= j1; j += 8)
          for (int l = 0; l < 8; ++l) s[l] += xr[j + l] * wc[j + l];
        float t = ((s[0] + s[4]) + (s[2] + s[6])) + ((s[1] + s[5]) + (s[3] + s[7]));
        for (; j < j1; ++j) t += xr[j] * wc[j];
        z[r * m + c] += t;
      }
    }
  }
}

void PortableBackward(const float* dz, const int* rows, size_t n, const float* x, size_t ld, int m, int d,
                      float* g) {
  std::fill(g, g + static_cast<size_t>(m) * d, 0.0f);
  for (int j0 = 0; j0 < d; j0 += kChunk) {
    const int j1 = std::min(d, j0 + kChunk);
    for (size_t r = 0; r < n; ++r) {
      const float* xr = x + static_cast<size_t>(rows[r]) * ld;
      for (int c = 0; c < m; ++c) {
        const float a = dz[r * m + c];
        float* gc = g + static_cast<size_t>(c) * d;
        for (int j = j0; j < j1; ++j) gc[j] += a * xr[j];
      }
    }
  }
}

#ifndef CT_HAVE_AVX2_KERNELS
bool Avx2Compiled() { return false; }
bool CpuHasAvx2Fma() { return false; }
void Avx2Forward(const float*, size_t, const int*, size_t, const float*, int, int, float*) {}
void Avx2Backward(const float*, const int*, size_t, const float*, size_t, int, int, float*) {}
#endif

}  // namespace internal

namespace {
bool UseAvx2() {
  static const bool use = internal::Avx2Compiled() && internal::CpuHasAvx2Fma();
  return use;
}
}  // namespace

void GatheredRowsTimesTransposed(const float* x, size_t ld, std::span<const int> rows, const float* w, int m,
                                 int d, float* z) {
  if (UseAvx2()) return internal::Avx2Forward(x, ld, rows.data(), rows.size(), w, m, d, z);
  internal::PortableForward(x, ld, rows.data(), rows.size(), w, m, d, z);
}

void TransposedTimesGatheredRows(const float* dz, std::span<const int> rows, const float* x, size_t ld, int m,
                                 int d, float* g) {
  if (UseAvx2()) return internal::Avx2Backward(dz, rows.data(), rows.size(), x, ld, m, d, g);
  internal::PortableBackward(dz, rows.data(), rows.size(), x, ld, m, d, g);
}

const char* KernelIsa() { return UseAvx2() ? "avx2+fma" : "portable"; }

}  // namespace concepttree::concept_layer::kernels
