// A side-camera recording turned into an episode (issue 11 item 5): a video (OpenCV videoio)
// or a folder of images (taken in file-name order), and a CSV of skill segments — a header row
// `skill,start_frame` (frame index in the recording) or `skill,start_s` (seconds from its
// start), then one row per skill in execution order. Each skill's window is resampled to 10 Hz
// from its start and keeps at most the first 50 frames (paper App. A.4), ending where the next
// skill starts; every kept frame is centre-cropped and resized like the camera path
// (image::Preprocess). Nothing is written or stored here: the result is a Recording for
// WriteEpisodeDir, which the store imports atomically.
//
//   ASSIGN_OR_RETURN(auto segments, ParseSegments(csv_text, "segments.csv"));
//   ASSIGN_OR_RETURN(Recording r, RecordingFromVideo("run3.mp4", segments, options));
//
// Errors name the file, the line and the problem: an unknown skill, segments out of order or
// past the end, an unreadable video or frame, a frame rate it cannot resample (below 10 Hz, or
// unknown without `fps`).
//
// Thread-safety: pure functions (each opens its own files).
#pragma once

#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "common/recording/episode_dir.h"

namespace concepttree::recording {

struct SkillSegment {
  std::string skill;
  int line = 0;          // in the CSV (for messages)
  int start_frame = -1;  // set when the CSV gives frames
  double start_s = -1;   // set when it gives seconds
};

absl::StatusOr<std::vector<SkillSegment>> ParseSegments(const std::string& csv_text, const std::string& source);

struct CameraImportOptions {
  std::string task;
  std::string split = "train";
  std::vector<std::string> concepts;  // the task's concept set, in order (the labels to come)
  std::vector<std::string> skills;    // the task's skill library: every segment's skill is one
  double fps = 0;          // the recording's frame rate; 0: the video's own (required for a folder)
  double target_hz = 10;   // the episode's rate (the paper records at 10 Hz)
  int window_frames = 50;  // frames kept per skill
  std::string note;        // provenance note (e.g. the command line)
};

absl::StatusOr<Recording> RecordingFromVideo(const std::string& video_path, const std::vector<SkillSegment>& segments,
                                             const CameraImportOptions& options);
absl::StatusOr<Recording> RecordingFromFrameFolder(const std::string& dir, const std::vector<SkillSegment>& segments,
                                                   const CameraImportOptions& options);

}  // namespace concepttree::recording
