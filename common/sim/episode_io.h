// The episode directory: `episode.json` plus one image per frame under `frames/`
// (docs/EPISODE_FORMAT.md). The store's importer and the real-robot importer read the same
// format; recorded episodes simply leave out the simulator's fields (truth, variation,
// similarity).
//
//   RETURN_IF_ERROR(WriteEpisodeDir(episode, "/data/cola/train_000"));
//   ASSIGN_OR_RETURN(Episode back, ReadEpisodeDir("/data/cola/train_000"));
//   ASSIGN_OR_RETURN(Episode meta, ReadEpisodeDir(dir, {.load_frames = false}));
//
// Reading validates everything and names what is wrong and where: a missing directory,
// episode.json or frame file (NotFound); malformed JSON, a wrong format/version, an unknown
// task, skill or concept, windows that do not tile the frames, label vectors of the wrong
// length or with values other than 0/1, a frame count or image size that does not match
// the metadata (InvalidArgument).
//
// Thread-safety: free functions; concurrent calls on different directories are safe.
#pragma once

#include <string>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "common/image/image.h"
#include "common/sim/episode.h"
#include "nlohmann/json.hpp"

namespace concepttree::sim {

inline constexpr char kEpisodeFormat[] = "concepttree-episode";
inline constexpr int kEpisodeFormatVersion = 1;

struct EpisodeWriteOptions {
  image::ImageFormat format = image::ImageFormat::kPng;
  int jpeg_quality = 95;
  int png_compression = 3;
};

struct EpisodeReadOptions {
  bool load_frames = true;  // false: metadata only, the frame files are only checked to exist
};

// Creates `dir` (and parents) if needed; overwrites episode.json and the frame files.
absl::Status WriteEpisodeDir(const Episode& episode, const std::string& dir, const EpisodeWriteOptions& options = {});
absl::StatusOr<Episode> ReadEpisodeDir(const std::string& dir, const EpisodeReadOptions& options = {});

// The metadata alone, as written to episode.json (frame file names with `extension`).
nlohmann::ordered_json EpisodeToJson(const Episode& episode, const std::string& extension = "png");
// Parses and validates episode.json content; `source` names it in error messages. Frames
// are not loaded (their windows get no images).
absl::StatusOr<Episode> EpisodeFromJson(const nlohmann::json& j, const std::string& source);

// Relative file name of frame `index`: "frames/000123.png".
std::string FrameFileName(int index, const std::string& extension = "png");

}  // namespace concepttree::sim
