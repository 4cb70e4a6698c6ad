// The AVX2 + FMA forms of dense_kernels.h, compiled with -mavx2 -mfma and called only after
// the CPU was checked. This unit includes no library header but the intrinsics, so none of its
// inline functions can stand in for a portable one at link time.
#include <immintrin.h>

#include <cstddef>

#include "common/concept/dense_kernels.h"

namespace concepttree::concept_layer::kernels::internal {
namespace {

constexpr int kChunk = 4096;  // as the portable kernels

inline int Min(int a, int b) { return a < b ? a : b; }

// ((v0 + v4) + (v2 + v6)) + ((v1 + v5) + (v3 + v7)).
inline float HorizontalSum(__m256 v) {
  const __m128 s = _mm_add_ps(_mm256_castps256_ps128(v), _mm256_extractf128_ps(v, 1));
  const __m128 t = _mm_add_ps(s, _mm_movehl_ps(s, s));
  return _mm_cvtss_f32(_mm_add_ss(t, _mm_shuffle_ps(t, t, 1)));
}

}  // namespace

bool Avx2Compiled() { return true; }

bool CpuHasAvx2Fma() { return __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma"); }

void Avx2Forward(const float* x, size_t ld, const int* rows, size_t n, const float* w, int m, int d, float* z) {
  for (size_t i = 0; i < n * static_cast<size_t>(m); ++i) z[i] = 0.0f;
  for (int j0 = 0; j0 < d; j0 += kChunk) {
    const int j1 = Min(d, j0 + kChunk);
    const int jv = j0 + (j1 - j0) / 8 * 8;
    for (size_t r = 0; r < n; ++r) {
      const float* xr = x + static_cast<size_t>(rows[r]) * ld;
      float* zr = z + r * m;
      int c = 0;
      for (; c + 4 <= m; c += 4) {  // four concepts share each load of the row
        const float* w0 = w + static_cast<size_t>(c) * d;
        const float* w1 = w0 + d;
        const float* w2 = w1 + d;
        const float* w3 = w2 + d;
        __m256 a0 = _mm256_setzero_ps(), a1 = _mm256_setzero_ps(), a2 = _mm256_setzero_ps(),
               a3 = _mm256_setzero_ps();
        for (int j = j0; j < jv; j += 8) {
          const __m256 xv = _mm256_loadu_ps(xr + j);
          a0 = _mm256_fmadd_ps(xv, _mm256_loadu_ps(w0 + j), a0);
          a1 = _mm256_fmadd_ps(xv, _mm256_loadu_ps(w1 + j), a1);
          a2 = _mm256_fmadd_ps(xv, _mm256_loadu_ps(w2 + j), a2);
          a3 = _mm256_fmadd_ps(xv, _mm256_loadu_ps(w3 + j), a3);
        }
        float t0 = HorizontalSum(a0), t1 = HorizontalSum(a1), t2 = HorizontalSum(a2), t3 = HorizontalSum(a3);
        for (int j = jv; j < j1; ++j) {
          t0 += xr[j] * w0[j];
          t1 += xr[j] * w1[j];
          t2 += xr[j] * w2[j];
          t3 += xr[j] * w3[j];
        }
        zr[c] += t0;
        zr[c + 1] += t1;
        zr[c + 2] += t2;
        zr[c + 3] += t3;
      }
      for (; c < m; ++c) {
        const float* wc = w + static_cast<size_t>(c) * d;
        __m256 a = _mm256_setzero_ps();
        for (int j = j0; j < jv; j += 8) a = _mm256_fmadd_ps(_mm256_loadu_ps(xr + j), _mm256_loadu_ps(wc + j), a);
        float t = HorizontalSum(a);
        for (int j = jv; j < j1; ++j) t += xr[j] * wc[j];
        zr[c] += t;
      }
    }
  }
}

void Avx2Backward(const float* dz, const int* rows, size_t n, const float* x, size_t ld, int m, int d, float* g) {
  for (size_t i = 0; i < static_cast<size_t>(m) * d; ++i) g[i] = 0.0f;
  for (int j0 = 0; j0 < d; j0 += kChunk) {
    const int j1 = Min(d, j0 + kChunk);
    const int jv = j0 + (j1 - j0) / 8 * 8;
    size_t r = 0;
    for (; r + 4 <= n; r += 4) {  // four rows per pass over G, added in row order
      const float* x0 = x + static_cast<size_t>(rows[r]) * ld;
      const float* x1 = x + static_cast<size_t>(rows[r + 1]) * ld;
      const float* x2 = x + static_cast<size_t>(rows[r + 2]) * ld;
      const float* x3 = x + static_cast<size_t>(rows[r + 3]) * ld;
      for (int c = 0; c < m; ++c) {
        const float s0 = dz[r * m + c], s1 = dz[(r + 1) * m + c], s2 = dz[(r + 2) * m + c],
                    s3 = dz[(r + 3) * m + c];
        const __m256 b0 = _mm256_set1_ps(s0), b1 = _mm256_set1_ps(s1), b2 = _mm256_set1_ps(s2),
                     b3 = _mm256_set1_ps(s3);
        float* gc = g + static_cast<size_t>(c) * d;
        for (int j = j0; j < jv; j += 8) {
          __m256 acc = _mm256_loadu_ps(gc + j);
          acc = _mm256_fmadd_ps(b0, _mm256_loadu_ps(x0 + j), acc);
          acc = _mm256_fmadd_ps(b1, _mm256_loadu_ps(x1 + j), acc);
          acc = _mm256_fmadd_ps(b2, _mm256_loadu_ps(x2 + j), acc);
          acc = _mm256_fmadd_ps(b3, _mm256_loadu_ps(x3 + j), acc);
          _mm256_storeu_ps(gc + j, acc);
        }
        for (int j = jv; j < j1; ++j) gc[j] = (((gc[j] + s0 * x0[j]) + s1 * x1[j]) + s2 * x2[j]) + s3 * x3[j];
      }
    }
    for (; r < n; ++r) {
      const float* xr = x + static_cast<size_t>(rows[r]) * ld;
      for (int c = 0; c < m; ++c) {
        const float s = dz[r * m + c];
        const __m256 b = _mm256_set1_ps(s);
        float* gc = g + static_cast<size_t>(c) * d;
        for (int j = j0; j < jv; j += 8)
          _mm256_storeu_ps(gc + j, _mm256_fmadd_ps(b, _mm256_loadu_ps(xr + j), _mm256_loadu_ps(gc + j)));
        for (int j = jv; j < j1; ++j) gc[j] += s * xr[j];
      }
    }
  }
}

}  // namespace concepttree::concept_layer::kernels::internal
