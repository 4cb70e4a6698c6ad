// SHA-256 (FIPS 180-4), used to name frame images by content: the store keeps each distinct
// image once, as <db>.frames/<first two hex digits>/<64 hex digits>.<ext>, and re-checks the
// digest on every read.
//
//   Sha256 h;
//   h.Update("ab");
//   h.Update("c");
//   std::string hex = Sha256::ToHex(h.Finish());  // "ba7816bf..."
//   std::string same = Sha256Hex("abc");
//
// Thread-safety: a Sha256 object is not thread-safe; Sha256Hex is a pure function.
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <string_view>

namespace concepttree::store {

class Sha256 {
 public:
  using Digest = std::array<uint8_t, 32>;

  Sha256();
  void Update(std::string_view bytes);
  // Pads, returns the digest and leaves the object to be discarded (or Reset()).
  Digest Finish();
  void Reset();

  static std::string ToHex(const Digest& digest);

 private:
  void Compress(const uint8_t* block);

  std::array<uint32_t, 8> state_;
  std::array<uint8_t, 64> buffer_;
  size_t buffered_ = 0;
  uint64_t total_bytes_ = 0;
};

// Lower-case hex SHA-256 of `bytes`.
std::string Sha256Hex(std::string_view bytes);

}  // namespace concepttree::store
