// ctree store import-recording --task T (--video FILE | --frames DIR) --segments FILE: a lab's
// side-camera recording as an episode (common/recording/camera_recording.h). The recording is
// converted here — 10 Hz windows of at most 50 frames from each skill's start, centre-cropped
// and resized like the camera path, checked against the task's skill library and concept set
// in the store — written as an episode directory under --staging (default ./ctree-imports, which
// must lie under the store's import root: `ctree stack up` uses the folder it runs in), and
// imported by the store in one transaction (StoreService.ImportEpisode). The staging copy is
// removed afterwards; on any error nothing is stored.
#include <cstdio>
#include <filesystem>

#include "absl/strings/str_cat.h"
#include "common/recording/camera_recording.h"
#include "common/util/csv.h"
#include "common/util/status_macros.h"
#include "common/util/uuid.h"
#include "concepttree/v1/store.grpc.pb.h"
#include "services/common/rpc.h"
#include "tools/ctree/client.h"
#include "tools/ctree/command.h"

namespace concepttree::cli {
namespace {

namespace fs = std::filesystem;
using services::Call;
using services::MakeChannel;
using Store = v1::StoreService::StubInterface;

// Long by design: a flat list of the command's flags, each checked where it is read.
absl::Status ImportRecording(Args& a) {
  ASSIGN_OR_RETURN(StackAddresses addr, AddressesFromFlags(a));
  const int dl = std::max(ClientDeadline(a), 120000);
  recording::CameraImportOptions o;
  ASSIGN_OR_RETURN(o.task, a.Required("task"));
  const std::string video = a.Get("video", ""), frames = a.Get("frames", "");
  ASSIGN_OR_RETURN(const std::string segments_file, a.Required("segments"));
  ASSIGN_OR_RETURN(o.fps, a.Double("fps", 0));
  o.split = a.Get("split", "train");
  const std::string episode_id = a.Get("episode-id", "");
  const std::string robot = a.Get("robot", "");
  const std::string staging = a.Get("staging", "ctree-imports");
  RETURN_IF_ERROR(a.CheckAllUsed());
  if (video.empty() == frames.empty()) return absl::InvalidArgumentError("give one of --video FILE or --frames DIR");
  if (o.fps < 0) return absl::InvalidArgumentError("--fps must be > 0");
  if (o.split != "train" && o.split != "test") return absl::InvalidArgumentError("--split must be train or test");

  auto store = v1::StoreService::NewStub(MakeChannel(addr.store));
  v1::GetConceptSetRequest cs;
  cs.set_task(o.task);
  ASSIGN_OR_RETURN(v1::GetConceptSetResponse set, Call("store.GetConceptSet", dl, *store, &Store::GetConceptSet, cs));
  for (const v1::Concept& c : set.concept_set().concepts()) o.concepts.push_back(c.name());
  v1::GetSkillLibraryRequest sl;
  sl.set_task(o.task);
  ASSIGN_OR_RETURN(v1::GetSkillLibraryResponse lib, Call("store.GetSkillLibrary", dl, *store, &Store::GetSkillLibrary, sl));
  for (const v1::Skill& s : lib.library().skills()) o.skills.push_back(s.name());
  o.note = absl::StrCat("ctree store import-recording ", video.empty() ? "--frames " + frames : "--video " + video,
                        " --segments ", segments_file);

  ASSIGN_OR_RETURN(std::string csv, util::ReadFile(segments_file));
  ASSIGN_OR_RETURN(std::vector<recording::SkillSegment> segments, recording::ParseSegments(csv, segments_file));
  ASSIGN_OR_RETURN(recording::Recording rec, video.empty() ? recording::RecordingFromFrameFolder(frames, segments, o)
                                                           : recording::RecordingFromVideo(video, segments, o));
  std::error_code ec;
  const fs::path dir = fs::absolute(fs::path(staging) / util::NewUuid(), ec);
  if (ec) return absl::InvalidArgumentError(absl::StrCat("--staging '", staging, "': ", ec.message()));
  absl::StatusOr<v1::ImportEpisodeResponse> imported = absl::UnknownError("not imported");
  if (absl::Status written = recording::WriteEpisodeDir(rec, dir.string()); !written.ok()) {
    imported = written;
  } else {
    v1::ImportEpisodeRequest req;
    req.set_path(dir.string());
    req.set_episode_id(episode_id);
    req.set_robot_id(robot);
    imported = Call("store.ImportEpisode", dl, *store, &Store::ImportEpisode, req);
  }
  fs::remove_all(dir, ec);  // the store keeps its own copy
  RETURN_IF_ERROR(imported.status());
  const v1::Episode& e = imported->episode();
  std::printf("imported %s: task %s, split %s, %d skills, %lld frames at %g Hz (from %dx%d, crop %d at %d,%d)\n",
              e.episode_id().c_str(), e.task().c_str(), e.split().c_str(), e.steps_size(),
              static_cast<long long>(e.num_frames()), rec.frame_rate_hz, rec.source_width, rec.source_height,
              rec.crop.side, rec.crop.x, rec.crop.y);
  for (const recording::RecordedWindow& w : rec.windows)
    std::printf("  step %d  %-32s %d frames\n", w.step, w.skill.c_str(), w.num_frames);
  return absl::OkStatus();
}

std::vector<Command> RecordingCommands() {
  return {{"store", "import-recording", "import a side-camera recording (video or image folder) with its skill segments",
           "usage: ctree store import-recording --task T (--video FILE | --frames DIR) --segments FILE\n"
           "                                    [--fps N] [--split train|test] [--episode-id ID] [--robot R]\n"
           "                                    [--staging DIR]\n"
           "  FILE of segments: CSV with the header skill,start_frame (frame index in the recording) or\n"
           "  skill,start_s (seconds from its start), one row per skill in execution order; quote a skill\n"
           "  with a comma (\"move(bread, plate)\",120). --fps: the recording's rate (required for a folder;\n"
           "  a video's own otherwise). Frames are resampled to 10 Hz and each skill keeps its first 50.\n"
           "  --staging: where the episode directory is written for the store to import (default\n"
           "  ./ctree-imports; it must be under the store's --import_root) and removed afterwards.\n",
           {},
           ImportRecording}};
}

}  // namespace

CT_REGISTER_COMMANDS(RecordingCommands);

}  // namespace concepttree::cli
