// episode.json (the recorded-episode format the store imports) on arbitrary text: JSON parse,
// then the format's validation (version, task, windows, labels, frame references).
#include <cstddef>
#include <cstdint>

#include <nlohmann/json.hpp>

#include "common/sim/episode_io.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const auto j = nlohmann::json::parse(data, data + size, /*cb=*/nullptr, /*allow_exceptions=*/false);
  if (j.is_discarded()) return 0;
  (void)concepttree::sim::EpisodeFromJson(j, "fuzz");
  return 0;
}
