// Random (version 4) UUIDs for decision, command and job ids.
//   std::string id = NewUuid();   // "3f1c6e2a-9b0d-4c1e-8f5a-2d7b9e0c4a61"
// Thread-safety: safe; each thread draws from its own seeded generator.
#pragma once

#include <cstdint>
#include <random>
#include <string>

namespace concepttree::util {

inline std::string NewUuid() {
  thread_local std::mt19937_64 rng([] {
    std::random_device rd;
    return (static_cast<uint64_t>(rd()) << 32) ^ rd();
  }());
  uint64_t a = rng(), b = rng();
  a = (a & 0xFFFFFFFFFFFF0FFFull) | 0x0000000000004000ull;  // version 4
  b = (b & 0x3FFFFFFFFFFFFFFFull) | 0x8000000000000000ull;  // variant 10
  static const char* hex = "0123456789abcdef";
  std::string s;
  s.reserve(36);
  auto put = [&](uint64_t v, int nibbles) {
    for (int i = nibbles - 1; i >= 0; --i) s.push_back(hex[(v >> (4 * i)) & 0xF]);
  };
  put(a >> 32, 8);
  s.push_back('-');
  put((a >> 16) & 0xFFFF, 4);
  s.push_back('-');
  put(a & 0xFFFF, 4);
  s.push_back('-');
  put(b >> 48, 4);
  s.push_back('-');
  put(b & 0xFFFFFFFFFFFFull, 12);
  return s;
}

}  // namespace concepttree::util
