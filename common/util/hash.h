// FNV-1a, 64-bit: a stable, fast content hash (not a cryptographic one) for encoder versions,
// model checksums and cache keys. Chain calls by passing the previous result as `h`.
//   uint64_t h = Fnv1a64(bytes);
//   h = Fnv1a64(row_pointer, row_bytes, h);
#pragma once

#include <cstddef>
#include <cstdint>
#include <string_view>

namespace concepttree::util {

inline constexpr uint64_t kFnv1a64Offset = 0xcbf29ce484222325ull;

inline uint64_t Fnv1a64(const void* data, size_t n, uint64_t h = kFnv1a64Offset) {
  const auto* p = static_cast<const unsigned char*>(data);
  for (size_t i = 0; i < n; ++i) {
    h ^= p[i];
    h *= 0x100000001b3ull;
  }
  return h;
}

inline uint64_t Fnv1a64(std::string_view bytes, uint64_t h = kFnv1a64Offset) {
  return Fnv1a64(bytes.data(), bytes.size(), h);
}

}  // namespace concepttree::util
