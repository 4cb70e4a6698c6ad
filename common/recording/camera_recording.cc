#include "common/recording/camera_recording.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <map>
#include <set>

#include "absl/strings/ascii.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "common/image/image.h"
#include "common/util/csv.h"
#include "common/util/status_macros.h"
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

namespace concepttree::recording {
namespace {

namespace fs = std::filesystem;

// The source frame indices each window keeps: from its start, one every source_fps / target_hz
// frames, before the next segment's start (or the end), at most window_frames.
struct WindowPlan {
  int step = 0;
  std::string skill;
  std::vector<int> source_frames;
};

absl::StatusOr<std::vector<WindowPlan>> Plan(const std::vector<SkillSegment>& segments, int total_frames, double fps,
                                             const CameraImportOptions& o, const std::string& what) {
  if (!(fps > 0) || !std::isfinite(fps))
    return absl::InvalidArgumentError(absl::StrCat(what, ": the frame rate is unknown; give it (--fps N)"));
  if (fps + 1e-9 < o.target_hz)
    return absl::InvalidArgumentError(absl::StrCat(what, " runs at ", fps, " frames/s; it cannot be resampled to ",
                                                   o.target_hz, " Hz (at least ", o.target_hz, " frames/s are needed)"));
  if (total_frames <= 0) return absl::InvalidArgumentError(absl::StrCat(what, " holds no frame"));
  if (segments.empty()) return absl::InvalidArgumentError("the segments file lists no skill");
  const std::set<std::string> skills(o.skills.begin(), o.skills.end());
  std::vector<int> starts;
  for (const SkillSegment& s : segments) {
    if (!skills.count(s.skill))
      return absl::InvalidArgumentError(absl::StrCat("segments line ", s.line, ": unknown skill '", s.skill,
                                                     "' (task '", o.task, "' has: ", absl::StrJoin(o.skills, ", "), ")"));
    const int start = s.start_frame >= 0 ? s.start_frame : static_cast<int>(std::llround(s.start_s * fps));
    if (start >= total_frames)
      return absl::OutOfRangeError(absl::StrCat("segments line ", s.line, ": '", s.skill, "' starts at frame ", start,
                                                " but ", what, " has ", total_frames, " frames"));
    if (!starts.empty() && start <= starts.back())
      return absl::InvalidArgumentError(absl::StrCat("segments line ", s.line, ": '", s.skill, "' starts at frame ", start,
                                                     ", not after the previous skill (frame ", starts.back(),
                                                     "): rows are in execution order"));
    starts.push_back(start);
  }
  std::vector<WindowPlan> plans;
  const double stride = fps / o.target_hz;
  for (size_t i = 0; i < segments.size(); ++i) {
    const int end = i + 1 < starts.size() ? starts[i + 1] : total_frames;
    WindowPlan p{static_cast<int>(i), segments[i].skill, {}};
    for (int k = 0; k < o.window_frames; ++k) {
      const int f = starts[i] + static_cast<int>(std::llround(k * stride));
      if (f >= end) break;
      p.source_frames.push_back(f);
    }
    plans.push_back(std::move(p));
  }
  return plans;
}

Recording Skeleton(const CameraImportOptions& o, const std::string& source_name) {
  Recording r;
  r.task = o.task;
  r.split = o.split;
  r.frame_rate_hz = o.target_hz;
  r.window_frames = o.window_frames;
  r.concepts = o.concepts;
  r.storage = FrameStorage::kCropped;
  r.frame_width = r.frame_height = image::kFrameSide;
  r.provenance.source = "recorded";
  r.provenance.generator = "ctree store import-recording";
  r.provenance.note = o.note.empty() ? source_name : o.note;
  r.simulator = nlohmann::ordered_json::object();
  return r;
}

// Fills the windows from the planned frames, read by `frame_at` in increasing index order.
absl::Status Fill(Recording* r, const std::vector<WindowPlan>& plans,
                  const std::function<absl::StatusOr<cv::Mat>(int index)>& frame_at) {
  int episode_frame = 0;
  for (const WindowPlan& p : plans) {
    RecordedWindow w;
    w.step = p.step;
    w.skill = p.skill;
    w.first_frame = episode_frame;
    for (int f : p.source_frames) {
      ASSIGN_OR_RETURN(cv::Mat rgb, frame_at(f));
      ASSIGN_OR_RETURN(image::PreprocessedFrame pf, image::Preprocess(rgb));
      if (r->source_width == 0) {
        r->source_width = pf.source_size.width;
        r->source_height = pf.source_size.height;
        r->crop = pf.crop;
      } else if (pf.source_size.width != r->source_width || pf.source_size.height != r->source_height) {
        return absl::InvalidArgumentError(absl::StrCat("frame ", f, " is ", pf.source_size.width, "x",
                                                       pf.source_size.height, ", the recording's first is ",
                                                       r->source_width, "x", r->source_height));
      }
      w.images.push_back(std::move(pf.image));
    }
    w.num_frames = static_cast<int>(w.images.size());
    episode_frame += w.num_frames;
    r->windows.push_back(std::move(w));
  }
  return absl::OkStatus();
}

}  // namespace

absl::StatusOr<std::vector<SkillSegment>> ParseSegments(const std::string& csv_text, const std::string& source) {
  ASSIGN_OR_RETURN(util::CsvTable t, util::ParseCsv(csv_text, source));
  std::vector<std::string> header;
  for (const std::string& h : t.header) header.push_back(absl::AsciiStrToLower(absl::StripAsciiWhitespace(h)));
  const bool frames = header == std::vector<std::string>{"skill", "start_frame"};
  const bool seconds = header == std::vector<std::string>{"skill", "start_s"};
  if (!frames && !seconds)
    return absl::InvalidArgumentError(absl::StrCat(source, ": the header must be 'skill,start_frame' or 'skill,start_s', got '",
                                                   absl::StrJoin(t.header, ","), "'"));
  std::vector<SkillSegment> out;
  for (size_t i = 0; i < t.rows.size(); ++i) {
    const int line = static_cast<int>(i) + 2;
    if (t.rows[i].size() != 2)
      return absl::InvalidArgumentError(absl::StrCat(source, " line ", line, ": ", t.rows[i].size(), " fields, 2 expected"));
    SkillSegment s;
    s.skill = std::string(absl::StripAsciiWhitespace(t.rows[i][0]));
    s.line = line;
    ASSIGN_OR_RETURN(double v, util::ParseCsvNumber(t, i, 1));
    if (frames) {
      if (v < 0 || v != std::floor(v) || v > 1e9)
        return absl::InvalidArgumentError(absl::StrCat(source, " line ", line, ": start_frame must be a whole number >= 0"));
      s.start_frame = static_cast<int>(v);
    } else {
      if (v < 0 || v > 1e7) return absl::InvalidArgumentError(absl::StrCat(source, " line ", line, ": start_s must be >= 0"));
      s.start_s = v;
    }
    if (s.skill.empty()) return absl::InvalidArgumentError(absl::StrCat(source, " line ", line, ": the skill is empty"));
    out.push_back(std::move(s));
  }
  return out;
}

absl::StatusOr<Recording> RecordingFromVideo(const std::string& video_path, const std::vector<SkillSegment>& segments,
                                             const CameraImportOptions& options) {
  cv::VideoCapture cap(video_path, cv::CAP_FFMPEG);
  if (!cap.isOpened()) return absl::InvalidArgumentError(absl::StrCat("cannot read video '", video_path, "'"));
  const double fps = options.fps > 0 ? options.fps : cap.get(cv::CAP_PROP_FPS);
  const int total = static_cast<int>(cap.get(cv::CAP_PROP_FRAME_COUNT));
  ASSIGN_OR_RETURN(std::vector<WindowPlan> plans,
                   Plan(segments, total, fps, options, absl::StrCat("video '", video_path, "'")));
  Recording r = Skeleton(options, video_path);
  int next = 0;  // the index the next read returns
  cv::Mat bgr;
  RETURN_IF_ERROR(Fill(&r, plans, [&](int index) -> absl::StatusOr<cv::Mat> {
    while (next <= index) {
      if (!cap.read(bgr) || bgr.empty())
        return absl::DataLossError(absl::StrCat("video '", video_path, "': frame ", next, " cannot be read (the file says ",
                                                total, " frames)"));
      ++next;
    }
    if (bgr.type() != CV_8UC3)
      return absl::InvalidArgumentError(absl::StrCat("video '", video_path, "': frames are not 8-bit colour"));
    cv::Mat rgb;
    cv::cvtColor(bgr, rgb, cv::COLOR_BGR2RGB);
    return rgb;
  }));
  return r;
}

absl::StatusOr<Recording> RecordingFromFrameFolder(const std::string& dir, const std::vector<SkillSegment>& segments,
                                                   const CameraImportOptions& options) {
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) return absl::InvalidArgumentError(absl::StrCat("'", dir, "' is not a folder"));
  std::vector<std::string> files;
  for (const auto& e : fs::directory_iterator(dir, ec)) {
    const std::string ext = absl::AsciiStrToLower(e.path().extension().string());
    if (e.is_regular_file() && (ext == ".png" || ext == ".jpg" || ext == ".jpeg")) files.push_back(e.path().string());
  }
  if (ec) return absl::InvalidArgumentError(absl::StrCat("cannot list '", dir, "': ", ec.message()));
  std::sort(files.begin(), files.end());
  if (options.fps <= 0)
    return absl::InvalidArgumentError(absl::StrCat("the frame rate of folder '", dir, "' is unknown; give it (--fps N)"));
  ASSIGN_OR_RETURN(std::vector<WindowPlan> plans,
                   Plan(segments, static_cast<int>(files.size()), options.fps, options,
                        absl::StrCat("folder '", dir, "' (", files.size(), " images)")));
  Recording r = Skeleton(options, dir);
  RETURN_IF_ERROR(Fill(&r, plans, [&](int index) -> absl::StatusOr<cv::Mat> {
    absl::StatusOr<std::string> bytes = util::ReadFile(files[index]);
    if (!bytes.ok()) return absl::InvalidArgumentError(absl::StrCat("cannot read '", files[index], "'"));
    absl::StatusOr<cv::Mat> rgb = image::DecodeImage(*bytes);
    if (!rgb.ok())
      return absl::InvalidArgumentError(absl::StrCat("'", files[index], "' is not a readable image: ", rgb.status().message()));
    return *rgb;
  }));
  return r;
}

}  // namespace concepttree::recording
