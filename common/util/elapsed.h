// Milliseconds on the steady clock, as the services' timings and logs report them.
//
//   const auto began = std::chrono::steady_clock::now();
//   ...
//   timings.set_tree_ms(util::MillisecondsSince(began));
//
// Thread-safety: pure functions.
#pragma once

#include <chrono>

namespace concepttree::util {

inline double Milliseconds(std::chrono::steady_clock::duration d) {
  return std::chrono::duration<double, std::milli>(d).count();
}

inline double MillisecondsSince(std::chrono::steady_clock::time_point t) {
  return Milliseconds(std::chrono::steady_clock::now() - t);
}

}  // namespace concepttree::util
