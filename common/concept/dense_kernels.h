// The two products that dominate concept-layer training, in float32 on rows picked from a
// row-major feature matrix, so a minibatch is never copied out of it:
//   forward   Z[r][c] = Σ_j X[rows[r]][j] · W[c][j]          (Z: rows × m, row-major)
//   backward  G[c][j] = Σ_r dZ[r][c] · X[rows[r]][j]         (G: m × d, row-major)
// X has `d` columns and row stride `ld` (≥ d); W and G are m × d, row-major.
//
// Two implementations: AVX2 + FMA (chosen at run time when the CPU has both) and portable C++.
// Both sum in a fixed order, so a result depends only on the inputs and on which one ran
// (`KernelIsa()` names it); they differ from each other in the last bits of float32.
//
// Thread-safety: pure functions of their arguments.
#pragma once

#include <cstddef>
#include <span>

namespace concepttree::concept_layer::kernels {

void GatheredRowsTimesTransposed(const float* x, size_t ld, std::span<const int> rows, const float* w, int m,
                                 int d, float* z);
void TransposedTimesGatheredRows(const float* dz, std::span<const int> rows, const float* x, size_t ld, int m,
                                 int d, float* g);

// "avx2+fma" or "portable".
const char* KernelIsa();

namespace internal {
// The implementations, for tests that compare them (rows as pointer and count, so the AVX2
// unit, compiled with other instruction-set flags, instantiates no library template).
void PortableForward(const float* x, size_t ld, const int* rows, size_t n, const float* w, int m, int d, float* z);
void PortableBackward(const float* dz, const int* rows, size_t n, const float* x, size_t ld, int m, int d, float* g);
// Avx2Compiled(): the build compiled the AVX2 unit; call Avx2* only when CpuHasAvx2Fma() too.
bool Avx2Compiled();
bool CpuHasAvx2Fma();
void Avx2Forward(const float* x, size_t ld, const int* rows, size_t n, const float* w, int m, int d, float* z);
void Avx2Backward(const float* dz, const int* rows, size_t n, const float* x, size_t ld, int m, int d, float* g);
}  // namespace internal

}  // namespace concepttree::concept_layer::kernels
