// The episode directory: `episode.json` plus one image per frame under `frames/`
// (docs/EPISODE_FORMAT.md). One format for every episode, whoever made it: the simulator
// writes it (sim/episode_io.h converts its episodes), a lab's recorder writes it for a real
// robot, and the store imports it. This room owns the format; it knows no task catalogue and
// no simulator.
//
//   ASSIGN_OR_RETURN(Recording rec, ReadEpisodeDir(dir, {.load_frames = false,
//                                                         .vocabulary = StoredVocabulary}));
//   RETURN_IF_ERROR(WriteEpisodeDir(rec, "/data/cola/train_000"));
//
// Reading validates everything and names what is wrong and where: a missing directory,
// episode.json or frame file (NotFound); malformed JSON, a wrong format/version, windows that
// do not tile the frames, label vectors of the wrong length or with values other than 0/1,
// a frame file outside the directory, a frame count or image size that does not match the
// metadata (InvalidArgument); and, where the caller gives a `vocabulary`, a concept list or a
// skill the task does not have (InvalidArgument) or a task it does not know (its error).
//
// Thread-safety: free functions; concurrent calls on different directories are safe.
#pragma once

#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "common/image/image.h"
#include "nlohmann/json.hpp"
#include <opencv2/core.hpp>

namespace concepttree::recording {

inline constexpr char kEpisodeFormat[] = "concepttree-episode";
inline constexpr int kEpisodeFormatVersion = 1;

// What pixels an episode keeps.
enum class FrameStorage {
  kCropped,  // the pipeline's input: the camera frame's centre square, resized
  kFull,     // the raw camera frame
  kNone,     // no pixels (labels and truth only)
};
std::string_view FrameStorageName(FrameStorage s);  // "crop", "full", "none"

struct Provenance {
  std::string source = "simulator";  // "simulator" or "recorded"
  std::string generator = "concepttree ct_sim";
  int generator_version = 1;
  std::string note = {};  // free text (the command that made it, ...)
};

// Who labelled the frames' concepts.
struct AnnotatorRecord {
  struct ErrorRates {
    double fp = 0;  // P(label 1 | concept false)
    double fn = 0;  // P(label 0 | concept true)
  };
  std::string id = {};             // "sim-vlm-v1", "openai"
  std::string kind = "simulated";  // "simulated" or the model, e.g. "gpt-5.1"
  uint64_t seed = 0;
  double uncertain_miss = 0.0;
  std::vector<ErrorRates> rates = {};  // per concept (empty when unknown)
  std::string labelled_frames = "first_frame_of_window";
  std::string model = {};  // a one-line description of how labels arise (simulated annotators)
};

// One skill and its frames. Per-frame vectors are empty or have one entry per frame.
struct RecordedWindow {
  int step = 0;  // 0-based position in the episode
  std::string skill;
  int first_frame = 0;  // episode frame index of the window's frame 0 (the decision frame)
  int num_frames = 0;
  std::vector<std::string> files;                // relative file names (storage != kNone)
  std::vector<cv::Mat> images;                   // RGB, when read with load_frames (or to write)
  std::vector<std::vector<uint8_t>> labels;      // the annotator's labels, in concept order
  std::vector<std::vector<uint8_t>> truth;       // ground truth (simulated episodes)
  std::vector<std::vector<float>> salience;      // how visible each concept is (with truth)
  std::vector<std::vector<float>> similarity;    // image-text similarity scores
};

struct Recording {
  std::string task;
  std::string split = "train";  // "train" or "test"
  uint64_t seed = 0;
  double frame_rate_hz = 10.0;
  int window_frames = 50;  // the recorder's window length (windows may be shorter)
  std::vector<std::string> concepts;  // the label order
  FrameStorage storage = FrameStorage::kCropped;
  int frame_width = 0, frame_height = 0;    // of the stored frames
  int source_width = 0, source_height = 0;  // of the camera
  image::CropRect crop;                     // of the camera frame
  Provenance provenance;
  std::optional<AnnotatorRecord> annotator;
  // The simulator's own sections ("variation", "similarity_annotator"), kept as written:
  // this room passes them through and never reads them.
  nlohmann::ordered_json simulator = nlohmann::ordered_json::object();
  std::string final_state;  // the scene after the last skill, as text (simulated)
  bool goal_reached = false;
  std::vector<RecordedWindow> windows;

  int num_frames() const;
};

// What a task allows: its concepts (in label order) and its skills. A reader given a lookup
// checks the episode against it; the lookup's own error (NotFound, FailedPrecondition …)
// is returned as it is.
struct TaskVocabulary {
  std::vector<std::string> concepts = {};
  std::vector<std::string> skills = {};
};
using VocabularyLookup = std::function<absl::StatusOr<TaskVocabulary>(const std::string& task)>;

struct WriteOptions {
  image::ImageFormat format = image::ImageFormat::kPng;
  int jpeg_quality = 95;
  int png_compression = 3;
};

struct ReadOptions {
  bool load_frames = true;      // false: metadata only, the frame files are only checked to exist
  VocabularyLookup vocabulary = {};  // empty: concepts and skills are not checked against a task
};

// Creates `dir` (and parents) if needed; overwrites episode.json and the frame files. The
// windows' `files` are ignored: frames are named FrameFileName(index, format).
absl::Status WriteEpisodeDir(const Recording& recording, const std::string& dir, const WriteOptions& options = {});
absl::StatusOr<Recording> ReadEpisodeDir(const std::string& dir, const ReadOptions& options = {});

// The metadata alone, as written to episode.json (frame file names with `extension`).
nlohmann::ordered_json RecordingToJson(const Recording& recording, const std::string& extension = "png");
// Parses and validates episode.json content; `source` names it in error messages. Frame
// files are named, not opened.
absl::StatusOr<Recording> RecordingFromJson(const nlohmann::json& j, const std::string& source,
                                            const VocabularyLookup& vocabulary = {});

// Relative file name of frame `index`: "frames/000123.png".
std::string FrameFileName(int index, const std::string& extension = "png");

}  // namespace concepttree::recording
