// The simulator's episodes in the episode directory (common/recording/episode_dir.h owns the
// format, docs/EPISODE_FORMAT.md): conversion between sim::Episode and recording::Recording,
// the simulator's own sections (variation, similarity annotator) and the task catalogue as
// the vocabulary episodes are checked against.
//
//   RETURN_IF_ERROR(WriteEpisodeDir(episode, "/data/cola/train_000"));
//   ASSIGN_OR_RETURN(Episode back, ReadEpisodeDir("/data/cola/train_000"));
//   ASSIGN_OR_RETURN(Episode meta, ReadEpisodeDir(dir, {.load_frames = false}));
//
// Reading validates what the format's reader does (recording::ReadEpisodeDir) and that the
// task, its concepts (exactly the task's, in its order) and skills are the catalogue's, and
// the simulator's sections (InvalidArgument, naming the file and field).
//
// Thread-safety: free functions; concurrent calls on different directories are safe.
#pragma once

#include <string>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "common/recording/episode_dir.h"
#include "common/sim/episode.h"
#include "nlohmann/json.hpp"

namespace concepttree::sim {

using EpisodeWriteOptions = recording::WriteOptions;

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

// The conversions (images are shared, not copied: cv::Mat headers).
recording::Recording ToRecording(const Episode& episode);
absl::StatusOr<Episode> FromRecording(recording::Recording recording, const std::string& source);

// The task catalogue as a vocabulary: an unknown task is InvalidArgument.
recording::VocabularyLookup CatalogueVocabulary();

using recording::FrameFileName;

}  // namespace concepttree::sim
