// Platform-independent random draws from std::mt19937_64 (the standard distributions are not
// the same on every library), so a seed gives the same shuffles and initial values everywhere.
//   std::mt19937_64 rng(seed);
//   size_t j = UniformIndex(rng, n);   // in [0, n)
//   double u = Uniform01(rng);         // in [0, 1)
//   Shuffle(order, rng);               // Fisher-Yates
#pragma once

#include <cstdint>
#include <limits>
#include <random>
#include <utility>
#include <vector>

namespace concepttree::util {

// Uniform integer in [0, n) by rejection; n > 0.
inline uint64_t UniformIndex(std::mt19937_64& rng, uint64_t n) {
  const uint64_t limit = std::numeric_limits<uint64_t>::max() - std::numeric_limits<uint64_t>::max() % n;
  uint64_t r;
  do {
    r = rng();
  } while (r >= limit);
  return r % n;
}

// Uniform double in [0, 1) from the top 53 bits.
inline double Uniform01(std::mt19937_64& rng) { return static_cast<double>(rng() >> 11) * 0x1.0p-53; }

// Fisher-Yates, from the back.
template <typename T>
void Shuffle(std::vector<T>& v, std::mt19937_64& rng) {
  for (size_t i = v.size(); i > 1; --i) std::swap(v[i - 1], v[UniformIndex(rng, i)]);
}

}  // namespace concepttree::util
