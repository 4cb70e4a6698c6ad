// Random (version 4) UUIDs for decision, command, session and job ids.
//   std::string id = NewUuid();   // "3f1c6e2a-9b0d-4c1e-8f5a-2d7b9e0c4a61"
//   std::string id = FormatUuidV4(rng(), rng());   // from a generator of the caller's
// NewUuid's bits come from the kernel's CSPRNG (getrandom): a session or command id seen by
// one peer does not predict the next (a seeded Mersenne Twister's would, after 312 outputs).
// Thread-safety: safe.
#pragma once

#include <sys/random.h>

#include <cerrno>
#include <cstdint>
#include <random>
#include <string>

namespace concepttree::util {

// The version 4 UUID made of 128 random bits (`hi`, `lo`): the version and variant bits are set.
inline std::string FormatUuidV4(uint64_t hi, uint64_t lo) {
  hi = (hi & 0xFFFFFFFFFFFF0FFFull) | 0x0000000000004000ull;  // version 4
  lo = (lo & 0x3FFFFFFFFFFFFFFFull) | 0x8000000000000000ull;  // variant 10
  static constexpr char kHex[] = "0123456789abcdef";
  std::string s;
  s.reserve(36);
  auto put = [&](uint64_t v, int nibbles) {
    for (int i = nibbles - 1; i >= 0; --i) s.push_back(kHex[(v >> (4 * i)) & 0xF]);
  };
  put(hi >> 32, 8);
  s.push_back('-');
  put((hi >> 16) & 0xFFFF, 4);
  s.push_back('-');
  put(hi & 0xFFFF, 4);
  s.push_back('-');
  put(lo >> 48, 4);
  s.push_back('-');
  put(lo & 0xFFFFFFFFFFFFull, 12);
  return s;
}

inline std::string NewUuid() {
  uint64_t bits[2] = {0, 0};
  size_t got = 0;
  while (got < sizeof bits) {
    const ssize_t n = getrandom(reinterpret_cast<char*>(bits) + got, sizeof bits - got, 0);
    if (n > 0) {
      got += static_cast<size_t>(n);
    } else if (errno != EINTR) {
      // No getrandom (a very old kernel): std::random_device reads the same kernel source.
      std::random_device rd;
      bits[0] = (static_cast<uint64_t>(rd()) << 32) ^ rd();
      bits[1] = (static_cast<uint64_t>(rd()) << 32) ^ rd();
      break;
    }
  }
  return FormatUuidV4(bits[0], bits[1]);
}

}  // namespace concepttree::util
