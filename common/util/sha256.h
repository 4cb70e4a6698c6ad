// SHA-256 (FIPS 180-4): content addresses. The store names frame images by it
// (<db>.frames/<first two hex digits>/<64 hex digits>.<ext>, re-checked on every read), and a
// trained model names its ONNX encoder file by it (EncoderInfo.model_sha256).
//
//   Sha256 h;
//   h.Update("ab");
//   h.Update("c");
//   std::string hex = Sha256::ToHex(h.Finish());  // "ba7816bf..."
//   std::string same = Sha256Hex("abc");
//
//   ASSIGN_OR_RETURN(std::string file_hex, Sha256OfFile("/models/resnet18.onnx"));
//
// Thread-safety: a Sha256 object is not thread-safe; Sha256Hex is a pure function.
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <string_view>

#include "absl/status/statusor.h"

namespace concepttree::util {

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

// Lower-case hex SHA-256 of a file's bytes, read in 1 MiB blocks; NOT_FOUND when it cannot
// be opened, DATA_LOSS when a read fails.
absl::StatusOr<std::string> Sha256OfFile(const std::string& path);

}  // namespace concepttree::util
