// Image decode and the paper's preprocessing on arbitrary bytes: what ingest does with a
// camera frame. Encoded images (PNG, JPEG; the header checks run before any decode) and raw
// RGB8 frames whose size comes from the first bytes.
#include <cstddef>
#include <cstdint>
#include <string_view>

#include "common/image/image.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  namespace im = concepttree::image;
  const std::string_view bytes(reinterpret_cast<const char*>(data), size);
  if (auto decoded = im::DecodeImage(bytes); decoded.ok()) (void)im::Preprocess(*decoded);
  if (size >= 2) {
    // A raw frame: width and height (1..64) and 1, 3 or 4 channels from the first two bytes,
    // the pixels after them.
    const int width = 1 + data[0] % 64, height = 1 + (data[1] & 0x3f);
    const int channels = (data[1] >> 6) == 0 ? 1 : (data[1] >> 6) == 1 ? 3 : 4;
    if (auto raw = im::FromRawRgb8(bytes.substr(2), width, height, channels); raw.ok()) (void)im::Preprocess(*raw);
  }
  return 0;
}
