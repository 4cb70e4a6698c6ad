// Store: episodes (with their steps) and frames (rows plus content-addressed image files or
// BLOBs), ValidateEpisode / ValidateFrame / ValidateFrameQuery. The episode-directory
// import is in episode_import.cc.
#include <limits>
#include <string_view>
#include <utility>

#include "absl/strings/str_cat.h"
#include "common/store/frame_files.h"
#include "common/util/sha256.h"
#include "common/store/store.h"
#include "common/store/store_internal.h"
#include "common/util/csv.h"
#include "common/util/identifier.h"
#include "common/util/status_macros.h"

namespace concepttree::store {

using internal::Exists;
using internal::Q;
using internal::SetTime;
using internal::ToNs;

namespace {

constexpr int kListFramesBatch = 64;

constexpr char kFrameColumns[] =
    "frame_id, coalesce(episode_id, ''), robot_id, camera_id, sequence, capture_ns, receive_ns, encoding, "
    "width, height, crop_x, crop_y, crop_side, crop_output_size, step, window_index, image_sha256, image_size";

bool StartsWith(const std::string& s, std::string_view prefix) {
  return s.size() >= prefix.size() && std::string_view(s).substr(0, prefix.size()) == prefix;
}

// The image bytes agree with frame.encoding (the store never decodes images).
absl::Status ValidateImageBytes(const v1::Frame& f) {
  switch (f.encoding()) {
    case v1::IMAGE_ENCODING_PNG:
      if (!StartsWith(f.image(), std::string_view("\x89PNG\r\n\x1a\n", 8)))
        return absl::InvalidArgumentError("frame.image does not start with the PNG signature but frame.encoding is PNG");
      break;
    case v1::IMAGE_ENCODING_JPEG:
      if (!StartsWith(f.image(), std::string_view("\xff\xd8\xff", 3)))
        return absl::InvalidArgumentError("frame.image does not start with a JPEG SOI marker but frame.encoding is JPEG");
      break;
    case v1::IMAGE_ENCODING_RAW_RGB8: {
      const int64_t want = int64_t{f.width()} * f.height() * 3;
      if (f.width() == 0 || f.height() == 0 || static_cast<int64_t>(f.image().size()) != want)
        return absl::InvalidArgumentError(
            absl::StrCat("frame.image holds ", f.image().size(), " bytes but RAW_RGB8 at frame.width x frame.height = ",
                         f.width(), " x ", f.height(), " needs ", want));
      break;
    }
    default:
      break;
  }
  return absl::OkStatus();
}

// The metadata columns of kFrameColumns (0..15); step and window index -1 = unset.
v1::Frame FrameMetaFromRow(const Statement& q) {
  v1::Frame f;
  f.set_frame_id(q.ColumnInt64(0));
  f.set_episode_id(q.ColumnText(1));
  f.set_robot_id(q.ColumnText(2));
  f.set_camera_id(q.ColumnText(3));
  f.set_sequence(q.ColumnInt64(4));
  if (int64_t t = q.ColumnInt64(5); t != 0) SetTime(t, f.mutable_capture_time());
  if (int64_t t = q.ColumnInt64(6); t != 0) SetTime(t, f.mutable_receive_time());
  f.set_encoding(static_cast<v1::ImageEncoding>(q.ColumnInt(7)));
  f.set_width(q.ColumnInt(8));
  f.set_height(q.ColumnInt(9));
  if (q.ColumnInt(10) || q.ColumnInt(11) || q.ColumnInt(12) || q.ColumnInt(13)) {
    f.mutable_crop()->set_x(q.ColumnInt(10));
    f.mutable_crop()->set_y(q.ColumnInt(11));
    f.mutable_crop()->set_side(q.ColumnInt(12));
    f.mutable_crop()->set_output_size(q.ColumnInt(13));
  }
  if (q.ColumnInt(14) >= 0) f.set_step(q.ColumnInt(14));
  if (q.ColumnInt(15) >= 0) f.set_window_index(q.ColumnInt(15));
  return f;
}

}  // namespace

// ---------------------------------------------------------------------------------------
// Validation

absl::Status ValidateFrame(const v1::Frame& f) {
  if (f.encoding() == v1::IMAGE_ENCODING_UNSPECIFIED)
    return absl::InvalidArgumentError(
        "frame.encoding is unset; set IMAGE_ENCODING_PNG, IMAGE_ENCODING_JPEG or IMAGE_ENCODING_RAW_RGB8");
  if (!v1::ImageEncoding_IsValid(f.encoding()))
    return absl::InvalidArgumentError(absl::StrCat("frame.encoding has unknown value ", f.encoding()));
  if (f.image().empty()) return absl::InvalidArgumentError("frame.image is empty");
  if (f.width() < 0 || f.height() < 0)
    return absl::InvalidArgumentError(
        absl::StrCat("frame.width and frame.height must be >= 0, got ", f.width(), " x ", f.height()));
  if (f.has_step() != f.has_window_index())
    return absl::InvalidArgumentError(absl::StrCat(
        "frame.step and frame.window_index go together (both set for a frame in a skill window, both unset "
        "outside one), got ", f.has_step() ? "step set" : "step unset", " and ",
        f.has_window_index() ? "window_index set" : "window_index unset"));
  if ((f.has_step() && f.step() < 0) || (f.has_window_index() && f.window_index() < 0))
    return absl::InvalidArgumentError(absl::StrCat("frame.step and frame.window_index must be >= 0 when set, got ",
                                                   f.step(), " and ", f.window_index(),
                                                   " (leave both unset for a frame outside a skill window)"));
  return ValidateImageBytes(f);
}

absl::Status ValidateEpisode(const v1::Episode& e) {
  // Ids travel into logs, reports and CLI tables: the identifier rule (common/util/identifier.h).
  RETURN_IF_ERROR(util::CheckIdentifier("episode.episode_id", e.episode_id()));
  RETURN_IF_ERROR(util::CheckIdentifier("episode.task", e.task()));
  if (!e.split().empty()) RETURN_IF_ERROR(util::CheckIdentifier("episode.split", e.split()));
  if (!e.robot_id().empty()) RETURN_IF_ERROR(util::CheckIdentifier("episode.robot_id", e.robot_id()));
  for (int i = 0; i < e.steps_size(); ++i) {
    const v1::EpisodeStep& s = e.steps(i);
    if (s.index() != i)
      return absl::InvalidArgumentError(
          absl::StrCat("episode.steps[", i, "].index is ", s.index(), "; steps must be numbered 0, 1, 2, ... in order"));
    if (s.skill().empty()) return absl::InvalidArgumentError(absl::StrCat("episode.steps[", i, "].skill is empty"));
    if (s.num_frames() < 0)
      return absl::InvalidArgumentError(
          absl::StrCat("episode.steps[", i, "].num_frames must be >= 0, got ", s.num_frames()));
  }
  return absl::OkStatus();
}

absl::Status ValidateFrameQuery(const FrameQuery& query) {
  if (query.episode_id.empty()) return absl::InvalidArgumentError("list_frames.episode_id is empty");
  return absl::OkStatus();
}

// ---------------------------------------------------------------------------------------
// Episodes

absl::Status Store::InsertEpisodeRows(const v1::Episode& e) {
  ASSIGN_OR_RETURN(bool exists, Exists(*db_, "SELECT 1 FROM episodes WHERE episode_id = ?", e.episode_id()));
  if (exists)
    return absl::AlreadyExistsError(
        absl::StrCat("episode ", Q(e.episode_id()), " already exists; episode ids are unique"));
  RETURN_IF_ERROR(EnsureTask(e.task()));
  {
    ASSIGN_OR_RETURN(Statement q, db_->Prepare("INSERT INTO episodes (episode_id, task, split, seed, robot_id, "
                                               "provenance, created_ns) VALUES (?, ?, ?, ?, ?, ?, ?)"));
    q.BindText(1, e.episode_id());
    q.BindText(2, e.task());
    q.BindText(3, e.split());
    q.BindInt64(4, static_cast<int64_t>(e.seed()));
    q.BindText(5, e.robot_id());
    q.BindText(6, e.provenance());
    q.BindInt64(7, e.has_created() ? ToNs(e.created()) : NowNs());
    RETURN_IF_ERROR(q.Run());
  }
  for (const v1::EpisodeStep& s : e.steps()) {
    ASSIGN_OR_RETURN(Statement q, db_->Prepare("INSERT INTO episode_steps (episode_id, step_index, skill, num_frames) "
                                               "VALUES (?, ?, ?, ?)"));
    q.BindText(1, e.episode_id());
    q.BindInt(2, s.index());
    q.BindText(3, s.skill());
    q.BindInt(4, s.num_frames());
    RETURN_IF_ERROR(q.Run());
  }
  return absl::OkStatus();
}

absl::StatusOr<v1::Episode> Store::ReadEpisode(const std::string& episode_id) {
  v1::Episode e;
  {
    ASSIGN_OR_RETURN(Statement q, db_->Prepare("SELECT task, split, seed, robot_id, provenance, created_ns "
                                               "FROM episodes WHERE episode_id = ?"));
    q.BindText(1, episode_id);
    ASSIGN_OR_RETURN(bool row, q.Step());
    if (!row) return absl::NotFoundError(absl::StrCat("episode ", Q(episode_id), " not found"));
    e.set_episode_id(episode_id);
    e.set_task(q.ColumnText(0));
    e.set_split(q.ColumnText(1));
    e.set_seed(static_cast<uint64_t>(q.ColumnInt64(2)));
    e.set_robot_id(q.ColumnText(3));
    e.set_provenance(q.ColumnText(4));
    SetTime(q.ColumnInt64(5), e.mutable_created());
  }
  {
    ASSIGN_OR_RETURN(Statement q, db_->Prepare("SELECT step_index, skill, num_frames FROM episode_steps "
                                               "WHERE episode_id = ? ORDER BY step_index"));
    q.BindText(1, episode_id);
    while (true) {
      ASSIGN_OR_RETURN(bool row, q.Step());
      if (!row) break;
      auto* s = e.add_steps();
      s->set_index(q.ColumnInt(0));
      s->set_skill(q.ColumnText(1));
      s->set_num_frames(q.ColumnInt(2));
    }
  }
  {
    ASSIGN_OR_RETURN(Statement q, db_->Prepare("SELECT count(*) FROM frames WHERE episode_id = ?"));
    q.BindText(1, episode_id);
    RETURN_IF_ERROR(q.Step().status());
    e.set_num_frames(q.ColumnInt64(0));
  }
  return e;
}

absl::StatusOr<v1::Episode> Store::CreateEpisode(const v1::Episode& episode) {
  RETURN_IF_ERROR(ValidateEpisode(episode));
  absl::MutexLock lock(&mu_);
  Transaction txn(db_.get());
  RETURN_IF_ERROR(txn.Begin());
  RETURN_IF_ERROR(InsertEpisodeRows(episode));
  ASSIGN_OR_RETURN(v1::Episode out, ReadEpisode(episode.episode_id()));
  RETURN_IF_ERROR(txn.Commit());
  return out;
}

absl::StatusOr<v1::Episode> Store::GetEpisode(const std::string& episode_id) {
  if (episode_id.empty()) return absl::InvalidArgumentError("episode_id is empty");
  absl::MutexLock lock(&mu_);
  return ReadEpisode(episode_id);
}

absl::StatusOr<std::vector<v1::Episode>> Store::ListEpisodes(const std::string& task, const std::string& split) {
  absl::MutexLock lock(&mu_);
  std::vector<std::string> ids;
  {
    std::string sql = "SELECT episode_id FROM episodes WHERE 1 = 1";
    if (!task.empty()) sql += " AND task = ?1";
    if (!split.empty()) sql += " AND split = ?2";
    sql += " ORDER BY created_ns, episode_id";
    ASSIGN_OR_RETURN(Statement q, db_->Prepare(sql));
    if (!task.empty()) q.BindText(1, task);
    if (!split.empty()) q.BindText(2, split);
    ASSIGN_OR_RETURN(ids, internal::FirstColumnTexts(q));
  }
  return internal::ReadEach(ids, [this](const std::string& id) { return ReadEpisode(id); });
}

// ---------------------------------------------------------------------------------------
// Frames

absl::StatusOr<int64_t> Store::InsertFrame(const v1::Frame& f, NewFileSet* new_files) {
  if (!f.episode_id().empty()) {
    ASSIGN_OR_RETURN(bool exists, Exists(*db_, "SELECT 1 FROM episodes WHERE episode_id = ?", f.episode_id()));
    if (!exists)
      return absl::FailedPreconditionError(absl::StrCat("frame.episode_id: episode ", Q(f.episode_id()),
                                                        " does not exist; create or import the episode first"));
  }
  const std::string sha = util::Sha256Hex(f.image());
  const bool in_db = frames_dir_.empty();
  if (!in_db) {
    const std::string path = FrameFilePath(frames_dir_, sha, f.encoding());
    ASSIGN_OR_RETURN(bool created,
                     WriteFrameFile(path, f.image()));
    if (created) new_files->Add(path);
  }
  ASSIGN_OR_RETURN(Statement q,
                   db_->Prepare("INSERT INTO frames (episode_id, robot_id, camera_id, sequence, capture_ns, receive_ns, "
                                "encoding, width, height, crop_x, crop_y, crop_side, crop_output_size, step, "
                                "window_index, image_sha256, image_size, image) "
                                "VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)"));
  q.BindTextOrNull(1, f.episode_id());
  q.BindText(2, f.robot_id());
  q.BindText(3, f.camera_id());
  q.BindInt64(4, f.sequence());
  q.BindInt64(5, f.has_capture_time() ? ToNs(f.capture_time()) : 0);
  q.BindInt64(6, f.has_receive_time() ? ToNs(f.receive_time()) : 0);
  q.BindInt(7, f.encoding());
  q.BindInt(8, f.width());
  q.BindInt(9, f.height());
  q.BindInt(10, f.crop().x());
  q.BindInt(11, f.crop().y());
  q.BindInt(12, f.crop().side());
  q.BindInt(13, f.crop().output_size());
  q.BindInt(14, f.has_step() ? f.step() : -1);  // -1: outside a window (the column's default)
  q.BindInt(15, f.has_window_index() ? f.window_index() : -1);
  q.BindText(16, sha);
  q.BindInt64(17, static_cast<int64_t>(f.image().size()));
  if (in_db) {
    q.BindBlob(18, f.image());
  } else {
    q.BindNull(18);
  }
  RETURN_IF_ERROR(q.Run());
  const int64_t frame_id = db_->LastInsertRowId();
  if (!f.episode_id().empty()) {
    // Decisions made on this frame before it was stored (they named its stream position).
    ASSIGN_OR_RETURN(Statement link,
                     db_->Prepare("UPDATE decisions SET frame_id = ? WHERE frame_id IS NULL AND episode_id = ? AND "
                                  "robot_id = ? AND camera_id = ? AND frame_sequence = ?"));
    link.BindInt64(1, frame_id);
    link.BindText(2, f.episode_id());
    link.BindText(3, f.robot_id());
    link.BindText(4, f.camera_id());
    link.BindInt64(5, f.sequence());
    RETURN_IF_ERROR(link.Run());
  }
  return frame_id;
}

absl::StatusOr<v1::Frame> Store::PutFrame(const v1::Frame& frame) {
  RETURN_IF_ERROR(ValidateFrame(frame));
  absl::MutexLock lock(&mu_);
  Transaction txn(db_.get());
  RETURN_IF_ERROR(txn.Begin());
  NewFileSet new_files;
  ASSIGN_OR_RETURN(int64_t id, InsertFrame(frame, &new_files));
  RETURN_IF_ERROR(txn.Commit());
  new_files.Keep();
  v1::Frame out = frame;
  out.clear_image();
  out.set_frame_id(id);
  return out;
}

absl::StatusOr<v1::Frame> Store::ReadFrameRow(const Statement& q, bool with_image) {
  v1::Frame f = FrameMetaFromRow(q);
  if (!with_image) return f;
  const std::string sha = q.ColumnText(16);
  const int64_t size = q.ColumnInt64(17);
  std::string bytes;
  std::string where;
  if (!q.ColumnIsNull(18)) {
    bytes = q.ColumnBlob(18);
    where = "its BLOB";
  } else {
    if (frames_dir_.empty())
      return absl::FailedPreconditionError(absl::StrCat(
          "frame ", f.frame_id(), " keeps its image in a file beside the database, but this store was opened with "
          "images in the database (frames_in_database or :memory:)"));
    where = FrameFilePath(frames_dir_, sha, f.encoding());
    absl::StatusOr<std::string> read = util::ReadFile(where);
    if (!read.ok())
      return absl::DataLossError(
          absl::StrCat("image of frame ", f.frame_id(), " is missing: ", read.status().message()));
    bytes = *std::move(read);
  }
  if (static_cast<int64_t>(bytes.size()) != size || util::Sha256Hex(bytes) != sha)
    return absl::DataLossError(absl::StrCat("image of frame ", f.frame_id(), " (", where,
                                            ") does not match its recorded SHA-256 ", sha, "; it was altered"));
  f.set_image(std::move(bytes));
  return f;
}

absl::StatusOr<v1::Frame> Store::GetFrame(int64_t frame_id) {
  if (frame_id <= 0) return absl::InvalidArgumentError(absl::StrCat("frame_id must be > 0, got ", frame_id));
  absl::MutexLock lock(&mu_);
  ASSIGN_OR_RETURN(Statement q,
                   db_->Prepare(absl::StrCat("SELECT ", kFrameColumns, ", image FROM frames WHERE frame_id = ?")));
  q.BindInt64(1, frame_id);
  ASSIGN_OR_RETURN(bool row, q.Step());
  if (!row) return absl::NotFoundError(absl::StrCat("frame ", frame_id, " not found"));
  return ReadFrameRow(q, /*with_image=*/true);
}

absl::Status Store::ListFrames(const FrameQuery& query, const std::function<absl::Status(const v1::Frame&)>& on_frame) {
  RETURN_IF_ERROR(ValidateFrameQuery(query));
  {
    absl::MutexLock lock(&mu_);
    ASSIGN_OR_RETURN(bool exists, Exists(*db_, "SELECT 1 FROM episodes WHERE episode_id = ?", query.episode_id));
    if (!exists) return absl::NotFoundError(absl::StrCat("episode ", Q(query.episode_id), " not found"));
  }
  const std::string sql = absl::StrCat(
      "SELECT ", kFrameColumns, query.with_images ? ", image" : ", NULL",
      " FROM frames WHERE episode_id = ?1 AND (sequence, frame_id) > (?2, ?3)",
      query.decision_frames_only ? " AND window_index = 0" : "", " ORDER BY sequence, frame_id LIMIT ?4");
  int64_t last_sequence = std::numeric_limits<int64_t>::min();
  int64_t last_id = 0;
  while (true) {
    // One batch under the mutex; the callbacks run without it.
    std::vector<v1::Frame> batch;
    {
      absl::MutexLock lock(&mu_);
      ASSIGN_OR_RETURN(Statement q, db_->Prepare(sql));
      q.BindText(1, query.episode_id);
      q.BindInt64(2, last_sequence);
      q.BindInt64(3, last_id);
      q.BindInt(4, kListFramesBatch);
      while (true) {
        ASSIGN_OR_RETURN(bool row, q.Step());
        if (!row) break;
        ASSIGN_OR_RETURN(v1::Frame f, ReadFrameRow(q, query.with_images));
        batch.push_back(std::move(f));
      }
    }
    for (const v1::Frame& f : batch) RETURN_IF_ERROR(on_frame(f));
    if (static_cast<int>(batch.size()) < kListFramesBatch) return absl::OkStatus();
    last_sequence = batch.back().sequence();
    last_id = batch.back().frame_id();
  }
}

}  // namespace concepttree::store
