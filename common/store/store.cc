#include "common/store/store.h"

#include <bit>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <limits>
#include <set>
#include <utility>
#include <variant>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/time/clock.h"
#include "common/model/model_file.h"
#include "common/store/frame_files.h"
#include "common/store/schema.h"
#include "common/store/sha256.h"
#include "common/util/csv.h"
#include "common/util/status_macros.h"
#include "common/util/uuid.h"

namespace concepttree::store {

static_assert(std::endian::native == std::endian::little,
              "the feature cache stores float32 vectors in host order; it assumes a little-endian host");

namespace {

constexpr int kListFramesBatch = 64;
constexpr int kDefaultAuditPageSize = 100;
constexpr int kMaxAuditPageSize = 1000;

int64_t ToNs(const google::protobuf::Timestamp& t) {
  return static_cast<int64_t>(t.seconds()) * 1000000000 + t.nanos();
}

void SetTime(int64_t ns, google::protobuf::Timestamp* t) {
  int64_t s = ns / 1000000000;
  int64_t n = ns % 1000000000;
  if (n < 0) {
    n += 1000000000;
    --s;
  }
  t->set_seconds(s);
  t->set_nanos(static_cast<int32_t>(n));
}

// Quotes a user-supplied id for messages.
std::string Q(const std::string& s) { return absl::StrCat("'", s, "'"); }

absl::Status Prefix(const absl::Status& s, const std::string& what) {
  if (s.ok()) return s;
  return absl::Status(s.code(), absl::StrCat(what, ": ", s.message()));
}

bool StartsWith(const std::string& s, std::string_view prefix) {
  return s.size() >= prefix.size() && std::string_view(s).substr(0, prefix.size()) == prefix;
}

absl::StatusOr<bool> ExistsId(Database& db, const std::string& sql, int64_t key) {
  ASSIGN_OR_RETURN(Statement q, db.Prepare(sql));
  q.BindInt64(1, key);
  return q.Step();
}

absl::Status ParseBlob(const std::string& bytes, google::protobuf::Message* m, const std::string& what) {
  if (!m->ParseFromString(bytes))
    return absl::DataLossError(absl::StrCat("stored ", what, " does not parse as ", m->GetTypeName(),
                                            "; the database is damaged"));
  return absl::OkStatus();
}

constexpr char kFrameColumns[] =
    "frame_id, coalesce(episode_id, ''), robot_id, camera_id, sequence, capture_ns, receive_ns, encoding, "
    "width, height, crop_x, crop_y, crop_side, crop_output_size, step, window_index, image_sha256, image_size";

constexpr char kDecisionColumns[] =
    "d.decision_id, d.model_version, coalesce(d.episode_id, ''), d.robot_id, coalesce(d.frame_id, 0), d.step, "
    "d.concepts, d.previous_concepts, d.path, d.skill, d.min_margin, d.time_ns, d.expected_skill, "
    "EXISTS (SELECT 1 FROM interventions i WHERE i.decision_id = d.decision_id)";

absl::StatusOr<v1::Decision> DecisionFromRow(const Statement& q) {
  v1::Decision d;
  d.set_decision_id(q.ColumnText(0));
  d.set_model_version(q.ColumnText(1));
  d.set_episode_id(q.ColumnText(2));
  d.set_robot_id(q.ColumnText(3));
  d.set_frame_id(q.ColumnInt64(4));
  d.set_step(q.ColumnInt(5));
  const std::string what = absl::StrCat("decision ", Q(d.decision_id()));
  RETURN_IF_ERROR(ParseBlob(q.ColumnBlob(6), d.mutable_concepts(), what + " concepts"));
  RETURN_IF_ERROR(ParseBlob(q.ColumnBlob(7), d.mutable_previous_concepts(), what + " previous_concepts"));
  RETURN_IF_ERROR(ParseBlob(q.ColumnBlob(8), d.mutable_path(), what + " path"));
  d.set_skill(q.ColumnText(9));
  d.set_min_margin(q.ColumnDouble(10));
  SetTime(q.ColumnInt64(11), d.mutable_time());
  d.set_expected_skill(q.ColumnText(12));
  d.set_intervened(q.ColumnBool(13));
  return d;
}

absl::Status FillLeafDistribution(Database& db, v1::Decision* d) {
  ASSIGN_OR_RETURN(Statement q, db.Prepare("SELECT skill, probability FROM decision_leaf_distribution "
                                           "WHERE decision_id = ? ORDER BY position"));
  q.BindText(1, d->decision_id());
  while (true) {
    ASSIGN_OR_RETURN(bool row, q.Step());
    if (!row) break;
    auto* p = d->add_leaf_distribution();
    p->set_skill(q.ColumnText(0));
    p->set_probability(q.ColumnDouble(1));
  }
  return absl::OkStatus();
}

std::string ValidatePathSteps(const v1::DecisionPath& path, const std::string& field) {
  for (int i = 0; i < path.steps_size(); ++i) {
    if (path.steps(i).concept_name().empty()) return absl::StrCat(field, ".steps[", i, "].concept_name is empty");
  }
  return "";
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

// ---------------------------------------------------------------------------------------
// Opening

Store::Store(StoreOptions options) : options_(std::move(options)) {}
Store::~Store() = default;

absl::StatusOr<std::unique_ptr<Store>> Store::Open(StoreOptions options) {
  std::unique_ptr<Store> s(new Store(std::move(options)));
  ASSIGN_OR_RETURN(s->db_, Database::Open(s->options_.database));
  const std::string& path = s->db_->options().path;
  RETURN_IF_ERROR(Prefix(ApplyMigrations(*s->db_), absl::StrCat("store ", Q(path))));
  if (!s->db_->IsInMemory() && !s->options_.frames_in_database) {
    s->frames_dir_ = path + ".frames";
    std::error_code ec;
    std::filesystem::create_directories(s->frames_dir_, ec);
    if (ec)
      return absl::FailedPreconditionError(
          absl::StrCat("cannot create the frame directory ", Q(s->frames_dir_), ": ", ec.message()));
  }
  std::random_device rd;
  std::seed_seq seq{rd(), rd(), rd(), rd(), rd(), rd(), rd(), rd()};
  s->uuid_rng_.seed(seq);
  return s;
}

absl::Time Store::Now() const { return options_.clock ? options_.clock() : absl::Now(); }
int64_t Store::NowNs() const { return absl::ToUnixNanos(Now()); }

std::string Store::NewUuid() {
  const uint64_t hi = uuid_rng_();
  return util::FormatUuidV4(hi, uuid_rng_());
}

absl::StatusOr<bool> Store::Exists(Database& db, const std::string& sql, const std::string& key) {
  ASSIGN_OR_RETURN(Statement q, db.Prepare(sql));
  q.BindText(1, key);
  return q.Step();
}

absl::Status Store::EnsureTask(const std::string& task) {
  ASSIGN_OR_RETURN(Statement q, db_->Prepare("INSERT OR IGNORE INTO tasks (task, created_ns) VALUES (?, ?)"));
  q.BindText(1, task);
  q.BindInt64(2, NowNs());
  return q.Run();
}

// ---------------------------------------------------------------------------------------
// Tasks

absl::StatusOr<std::vector<std::string>> Store::ListTasks() {
  absl::MutexLock lock(&mu_);
  ASSIGN_OR_RETURN(Statement q, db_->Prepare("SELECT task FROM tasks ORDER BY task"));
  std::vector<std::string> out;
  while (true) {
    ASSIGN_OR_RETURN(bool row, q.Step());
    if (!row) break;
    out.push_back(q.ColumnText(0));
  }
  return out;
}

// ---------------------------------------------------------------------------------------
// Concept sets

absl::StatusOr<v1::ConceptSet> Store::ReadConceptSet(const std::string& task, int version) {
  ASSIGN_OR_RETURN(Statement q,
                   db_->Prepare(version == 0 ? "SELECT concept_set_id, version, frozen FROM concept_sets "
                                               "WHERE task = ? ORDER BY version DESC LIMIT 1"
                                             : "SELECT concept_set_id, version, frozen FROM concept_sets "
                                               "WHERE task = ? AND version = ?"));
  q.BindText(1, task);
  if (version != 0) q.BindInt(2, version);
  ASSIGN_OR_RETURN(bool row, q.Step());
  if (!row) {
    if (version == 0) return absl::NotFoundError(absl::StrCat("task ", Q(task), " has no concept set"));
    return absl::NotFoundError(absl::StrCat("concept set ", Q(task), " version ", version, " not found"));
  }
  const int64_t id = q.ColumnInt64(0);
  v1::ConceptSet set;
  set.set_task(task);
  set.set_version(q.ColumnInt(1));
  set.set_frozen(q.ColumnBool(2));
  ASSIGN_OR_RETURN(Statement c,
                   db_->Prepare("SELECT name, description FROM concepts WHERE concept_set_id = ? ORDER BY position"));
  c.BindInt64(1, id);
  while (true) {
    ASSIGN_OR_RETURN(bool crow, c.Step());
    if (!crow) break;
    auto* c_out = set.add_concepts();
    c_out->set_name(c.ColumnText(0));
    c_out->set_description(c.ColumnText(1));
  }
  return set;
}

absl::Status Store::InsertConcepts(int64_t concept_set_id, const v1::ConceptSet& set) {
  for (int i = 0; i < set.concepts_size(); ++i) {
    ASSIGN_OR_RETURN(Statement c, db_->Prepare("INSERT INTO concepts (concept_set_id, position, name, description) "
                                               "VALUES (?, ?, ?, ?)"));
    c.BindInt64(1, concept_set_id);
    c.BindInt(2, i);
    c.BindText(3, set.concepts(i).name());
    c.BindText(4, set.concepts(i).description());
    RETURN_IF_ERROR(c.Run());
  }
  if (set.frozen()) {
    ASSIGN_OR_RETURN(Statement f, db_->Prepare("UPDATE concept_sets SET frozen = 1 WHERE concept_set_id = ?"));
    f.BindInt64(1, concept_set_id);
    RETURN_IF_ERROR(f.Run());
  }
  return absl::OkStatus();
}

absl::Status Store::InsertConceptSetRows(const v1::ConceptSet& set) {
  RETURN_IF_ERROR(EnsureTask(set.task()));
  const int64_t now = NowNs();
  {
    ASSIGN_OR_RETURN(Statement ins, db_->Prepare("INSERT INTO concept_sets (task, version, frozen, created_ns, "
                                                 "updated_ns) VALUES (?, ?, 0, ?, ?)"));
    ins.BindText(1, set.task());
    ins.BindInt(2, set.version());
    ins.BindInt64(3, now);
    ins.BindInt64(4, now);
    RETURN_IF_ERROR(ins.Run());
  }
  return InsertConcepts(db_->LastInsertRowId(), set);
}

absl::StatusOr<v1::ConceptSet> Store::PutConceptSet(const v1::ConceptSet& in) {
  if (in.task().empty()) return absl::InvalidArgumentError("concept_set.task is empty");
  if (in.version() < 0)
    return absl::InvalidArgumentError(absl::StrCat("concept_set.version must be >= 0 (0 = next), got ", in.version()));
  if (in.concepts_size() == 0) return absl::InvalidArgumentError("concept_set.concepts is empty");
  std::set<std::string> names;
  for (int i = 0; i < in.concepts_size(); ++i) {
    const std::string& n = in.concepts(i).name();
    if (n.empty()) return absl::InvalidArgumentError(absl::StrCat("concept_set.concepts[", i, "].name is empty"));
    if (!names.insert(n).second)
      return absl::InvalidArgumentError(absl::StrCat("concept_set.concepts[", i, "].name ", Q(n), " appears twice"));
  }

  absl::MutexLock lock(&mu_);
  Transaction txn(db_.get());
  RETURN_IF_ERROR(txn.Begin());
  RETURN_IF_ERROR(EnsureTask(in.task()));
  int version = in.version();
  int64_t id = 0;
  const int64_t now = NowNs();
  if (version == 0) {
    ASSIGN_OR_RETURN(Statement q, db_->Prepare("SELECT coalesce(max(version), 0) + 1 FROM concept_sets WHERE task = ?"));
    q.BindText(1, in.task());
    RETURN_IF_ERROR(q.Step().status());
    version = q.ColumnInt(0);
  } else {
    ASSIGN_OR_RETURN(Statement q, db_->Prepare("SELECT concept_set_id, frozen FROM concept_sets "
                                               "WHERE task = ? AND version = ?"));
    q.BindText(1, in.task());
    q.BindInt(2, version);
    ASSIGN_OR_RETURN(bool row, q.Step());
    if (row) {
      id = q.ColumnInt64(0);
      if (q.ColumnBool(1)) {
        // A retry of the very same frozen set is harmless; anything else is a change.
        ASSIGN_OR_RETURN(v1::ConceptSet existing, ReadConceptSet(in.task(), version));
        v1::ConceptSet same = in;
        same.set_frozen(true);
        if (same.SerializeAsString() == existing.SerializeAsString()) return existing;
        return absl::FailedPreconditionError(
            absl::StrCat("concept set ", Q(in.task()), " version ", version,
                         " is frozen and never changes; store the edit as a new version (version 0)"));
      }
    }
  }
  if (id == 0) {
    v1::ConceptSet numbered = in;
    numbered.set_version(version);
    RETURN_IF_ERROR(InsertConceptSetRows(numbered));
  } else {
    ASSIGN_OR_RETURN(Statement del, db_->Prepare("DELETE FROM concepts WHERE concept_set_id = ?"));
    del.BindInt64(1, id);
    RETURN_IF_ERROR(del.Run());
    ASSIGN_OR_RETURN(Statement upd, db_->Prepare("UPDATE concept_sets SET updated_ns = ? WHERE concept_set_id = ?"));
    upd.BindInt64(1, now);
    upd.BindInt64(2, id);
    RETURN_IF_ERROR(upd.Run());
    RETURN_IF_ERROR(InsertConcepts(id, in));
  }
  ASSIGN_OR_RETURN(v1::ConceptSet out, ReadConceptSet(in.task(), version));
  RETURN_IF_ERROR(txn.Commit());
  return out;
}

absl::StatusOr<v1::ConceptSet> Store::GetConceptSet(const std::string& task, int version) {
  if (task.empty()) return absl::InvalidArgumentError("task is empty");
  if (version < 0) return absl::InvalidArgumentError(absl::StrCat("version must be >= 0 (0 = latest), got ", version));
  absl::MutexLock lock(&mu_);
  return ReadConceptSet(task, version);
}

absl::StatusOr<std::vector<v1::ConceptSet>> Store::ListConceptSets(const std::string& task) {
  if (task.empty()) return absl::InvalidArgumentError("task is empty");
  absl::MutexLock lock(&mu_);
  std::vector<int> versions;
  {
    ASSIGN_OR_RETURN(Statement q, db_->Prepare("SELECT version FROM concept_sets WHERE task = ? ORDER BY version"));
    q.BindText(1, task);
    while (true) {
      ASSIGN_OR_RETURN(bool row, q.Step());
      if (!row) break;
      versions.push_back(q.ColumnInt(0));
    }
  }
  std::vector<v1::ConceptSet> out;
  for (int v : versions) {
    ASSIGN_OR_RETURN(v1::ConceptSet s, ReadConceptSet(task, v));
    out.push_back(std::move(s));
  }
  return out;
}

absl::StatusOr<v1::ConceptSet> Store::FreezeConceptSet(const std::string& task, int version) {
  if (task.empty()) return absl::InvalidArgumentError("task is empty");
  if (version < 0) return absl::InvalidArgumentError(absl::StrCat("version must be >= 0 (0 = latest), got ", version));
  absl::MutexLock lock(&mu_);
  Transaction txn(db_.get());
  RETURN_IF_ERROR(txn.Begin());
  ASSIGN_OR_RETURN(v1::ConceptSet set, ReadConceptSet(task, version));
  if (set.frozen()) return set;
  ASSIGN_OR_RETURN(Statement f, db_->Prepare("UPDATE concept_sets SET frozen = 1, updated_ns = ? "
                                             "WHERE task = ? AND version = ?"));
  f.BindInt64(1, NowNs());
  f.BindText(2, task);
  f.BindInt(3, set.version());
  RETURN_IF_ERROR(f.Run());
  RETURN_IF_ERROR(txn.Commit());
  set.set_frozen(true);
  return set;
}

// ---------------------------------------------------------------------------------------
// Skill libraries

absl::StatusOr<v1::SkillLibrary> Store::PutSkillLibrary(const v1::SkillLibrary& lib) {
  if (lib.task().empty()) return absl::InvalidArgumentError("skill_library.task is empty");
  if (lib.skills_size() == 0) return absl::InvalidArgumentError("skill_library.skills is empty");
  std::set<std::string> names;
  for (int i = 0; i < lib.skills_size(); ++i) {
    const std::string& n = lib.skills(i).name();
    if (n.empty()) return absl::InvalidArgumentError(absl::StrCat("skill_library.skills[", i, "].name is empty"));
    if (!names.insert(n).second)
      return absl::InvalidArgumentError(absl::StrCat("skill_library.skills[", i, "].name ", Q(n), " appears twice"));
  }
  for (int i = 0; i < lib.expert_sequence_size(); ++i) {
    if (!names.count(lib.expert_sequence(i)))
      return absl::InvalidArgumentError(absl::StrCat("skill_library.expert_sequence[", i, "] ",
                                                     Q(lib.expert_sequence(i)), " is not one of the library's skills"));
  }
  absl::MutexLock lock(&mu_);
  Transaction txn(db_.get());
  RETURN_IF_ERROR(txn.Begin());
  RETURN_IF_ERROR(UpsertSkillLibrary(lib));
  RETURN_IF_ERROR(txn.Commit());
  return lib;
}

absl::Status Store::UpsertSkillLibrary(const v1::SkillLibrary& lib) {
  RETURN_IF_ERROR(EnsureTask(lib.task()));
  ASSIGN_OR_RETURN(Statement q, db_->Prepare("INSERT INTO skill_libraries (task, library, updated_ns) VALUES (?, ?, ?) "
                                             "ON CONFLICT (task) DO UPDATE SET library = excluded.library, "
                                             "updated_ns = excluded.updated_ns"));
  q.BindText(1, lib.task());
  q.BindBlob(2, lib.SerializeAsString());
  q.BindInt64(3, NowNs());
  return q.Run();
}

absl::StatusOr<v1::SkillLibrary> Store::GetSkillLibrary(const std::string& task) {
  if (task.empty()) return absl::InvalidArgumentError("task is empty");
  absl::MutexLock lock(&mu_);
  ASSIGN_OR_RETURN(Statement q, db_->Prepare("SELECT library FROM skill_libraries WHERE task = ?"));
  q.BindText(1, task);
  ASSIGN_OR_RETURN(bool row, q.Step());
  if (!row) return absl::NotFoundError(absl::StrCat("task ", Q(task), " has no skill library"));
  v1::SkillLibrary lib;
  RETURN_IF_ERROR(ParseBlob(q.ColumnBlob(0), &lib, absl::StrCat("skill library of ", Q(task))));
  return lib;
}

// ---------------------------------------------------------------------------------------
// Episodes

absl::Status ValidateEpisode(const v1::Episode& e) {
  if (e.episode_id().empty()) return absl::InvalidArgumentError("episode.episode_id is empty");
  if (e.task().empty()) return absl::InvalidArgumentError("episode.task is empty");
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
    while (true) {
      ASSIGN_OR_RETURN(bool row, q.Step());
      if (!row) break;
      ids.push_back(q.ColumnText(0));
    }
  }
  std::vector<v1::Episode> out;
  for (const std::string& id : ids) {
    ASSIGN_OR_RETURN(v1::Episode e, ReadEpisode(id));
    out.push_back(std::move(e));
  }
  return out;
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
  const std::string sha = Sha256Hex(f.image());
  const bool in_db = frames_dir_.empty();
  if (!in_db) {
    const std::string path = FrameFilePath(frames_dir_, sha, f.encoding());
    ASSIGN_OR_RETURN(bool created,
                     WriteFrameFile(path, f.image(),
                                    options_.database.synchronous == DatabaseOptions::Synchronous::kFull));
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
  return db_->LastInsertRowId();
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
  if (static_cast<int64_t>(bytes.size()) != size || Sha256Hex(bytes) != sha)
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

absl::Status Store::ListFrames(const v1::ListFramesRequest& request,
                               const std::function<absl::Status(const v1::Frame&)>& on_frame) {
  if (request.episode_id().empty()) return absl::InvalidArgumentError("list_frames.episode_id is empty");
  {
    absl::MutexLock lock(&mu_);
    ASSIGN_OR_RETURN(bool exists, Exists(*db_, "SELECT 1 FROM episodes WHERE episode_id = ?", request.episode_id()));
    if (!exists) return absl::NotFoundError(absl::StrCat("episode ", Q(request.episode_id()), " not found"));
  }
  const std::string sql = absl::StrCat(
      "SELECT ", kFrameColumns, request.with_images() ? ", image" : ", NULL",
      " FROM frames WHERE episode_id = ?1 AND (sequence, frame_id) > (?2, ?3)",
      request.decision_frames_only() ? " AND window_index = 0" : "", " ORDER BY sequence, frame_id LIMIT ?4");
  int64_t last_sequence = std::numeric_limits<int64_t>::min();
  int64_t last_id = 0;
  while (true) {
    std::vector<v1::Frame> batch;
    {
      absl::MutexLock lock(&mu_);
      ASSIGN_OR_RETURN(Statement q, db_->Prepare(sql));
      q.BindText(1, request.episode_id());
      q.BindInt64(2, last_sequence);
      q.BindInt64(3, last_id);
      q.BindInt(4, kListFramesBatch);
      while (true) {
        ASSIGN_OR_RETURN(bool row, q.Step());
        if (!row) break;
        ASSIGN_OR_RETURN(v1::Frame f, ReadFrameRow(q, request.with_images()));
        batch.push_back(std::move(f));
      }
    }
    for (const v1::Frame& f : batch) RETURN_IF_ERROR(on_frame(f));
    if (static_cast<int>(batch.size()) < kListFramesBatch) return absl::OkStatus();
    last_sequence = batch.back().sequence();
    last_id = batch.back().frame_id();
  }
}

// ---------------------------------------------------------------------------------------
// Labels

static absl::Status ValidateLabel(const v1::Label& l, int i) {
  const std::string f = absl::StrCat("labels[", i, "]");
  if (l.frame_id() <= 0) return absl::InvalidArgumentError(absl::StrCat(f, ".frame_id must be > 0, got ", l.frame_id()));
  if (l.concept_name().empty()) return absl::InvalidArgumentError(absl::StrCat(f, ".concept_name is empty"));
  if (l.value() != 0 && l.value() != 1)
    return absl::InvalidArgumentError(absl::StrCat(f, ".value must be 0 or 1, got ", l.value()));
  if (l.annotator().empty()) return absl::InvalidArgumentError(absl::StrCat(f, ".annotator is empty"));
  return absl::OkStatus();
}

absl::Status Store::UpsertLabel(const v1::Label& l, int64_t now_ns) {
  ASSIGN_OR_RETURN(Statement q,
                   db_->Prepare("INSERT INTO labels (frame_id, concept_name, value, annotator, model, prompt_version, "
                                "raw_reply, copied_from_window_start, created_ns) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?) "
                                "ON CONFLICT (frame_id, concept_name, annotator, model, prompt_version) DO UPDATE SET "
                                "value = excluded.value, raw_reply = excluded.raw_reply, "
                                "copied_from_window_start = excluded.copied_from_window_start, "
                                "created_ns = excluded.created_ns"));
  q.BindInt64(1, l.frame_id());
  q.BindText(2, l.concept_name());
  q.BindInt(3, l.value());
  q.BindText(4, l.annotator());
  q.BindText(5, l.model());
  q.BindText(6, l.prompt_version());
  q.BindText(7, l.raw_reply());
  q.BindBool(8, l.copied_from_window_start());
  q.BindInt64(9, now_ns);
  return q.Run();
}

absl::StatusOr<int> Store::PutLabels(const v1::PutLabelsRequest& request) {
  for (int i = 0; i < request.labels_size(); ++i) RETURN_IF_ERROR(ValidateLabel(request.labels(i), i));
  absl::MutexLock lock(&mu_);
  Transaction txn(db_.get());
  RETURN_IF_ERROR(txn.Begin());
  std::set<int64_t> known_frames;
  const int64_t now = NowNs();
  for (int i = 0; i < request.labels_size(); ++i) {
    const v1::Label& l = request.labels(i);
    if (!known_frames.count(l.frame_id())) {
      ASSIGN_OR_RETURN(bool exists, ExistsId(*db_, "SELECT 1 FROM frames WHERE frame_id = ?", l.frame_id()));
      if (!exists)
        return absl::FailedPreconditionError(
            absl::StrCat("labels[", i, "].frame_id: frame ", l.frame_id(), " does not exist; store the frame first"));
      known_frames.insert(l.frame_id());
    }
    RETURN_IF_ERROR(UpsertLabel(l, now));
  }
  RETURN_IF_ERROR(txn.Commit());
  return request.labels_size();
}

absl::StatusOr<std::vector<v1::Label>> Store::ListLabels(const std::string& episode_id, const std::string& annotator) {
  if (episode_id.empty()) return absl::InvalidArgumentError("list_labels.episode_id is empty");
  absl::MutexLock lock(&mu_);
  ASSIGN_OR_RETURN(bool exists, Exists(*db_, "SELECT 1 FROM episodes WHERE episode_id = ?", episode_id));
  if (!exists) return absl::NotFoundError(absl::StrCat("episode ", Q(episode_id), " not found"));
  ASSIGN_OR_RETURN(
      Statement q,
      db_->Prepare(absl::StrCat("SELECT l.frame_id, l.concept_name, l.value, l.annotator, l.model, l.prompt_version, "
                                "l.raw_reply, l.copied_from_window_start FROM labels l "
                                "JOIN frames f ON f.frame_id = l.frame_id WHERE f.episode_id = ?1",
                                annotator.empty() ? "" : " AND l.annotator = ?2",
                                " ORDER BY l.frame_id, l.concept_name, l.annotator, l.model, l.prompt_version")));
  q.BindText(1, episode_id);
  if (!annotator.empty()) q.BindText(2, annotator);
  std::vector<v1::Label> out;
  while (true) {
    ASSIGN_OR_RETURN(bool row, q.Step());
    if (!row) break;
    v1::Label& l = out.emplace_back();
    l.set_frame_id(q.ColumnInt64(0));
    l.set_concept_name(q.ColumnText(1));
    l.set_value(q.ColumnInt(2));
    l.set_annotator(q.ColumnText(3));
    l.set_model(q.ColumnText(4));
    l.set_prompt_version(q.ColumnText(5));
    l.set_raw_reply(q.ColumnText(6));
    l.set_copied_from_window_start(q.ColumnBool(7));
  }
  return out;
}

// ---------------------------------------------------------------------------------------
// Features

absl::StatusOr<int> Store::PutFeatures(const v1::PutFeaturesRequest& request) {
  if (request.encoder_id().empty()) return absl::InvalidArgumentError("put_features.encoder_id is empty");
  if (request.encoder_version().empty()) return absl::InvalidArgumentError("put_features.encoder_version is empty");
  int dim = 0;
  for (int i = 0; i < request.features_size(); ++i) {
    const v1::FrameFeatures& f = request.features(i);
    if (f.frame_id() <= 0)
      return absl::InvalidArgumentError(absl::StrCat("features[", i, "].frame_id must be > 0, got ", f.frame_id()));
    if (f.values_size() == 0) return absl::InvalidArgumentError(absl::StrCat("features[", i, "].values is empty"));
    for (float v : f.values())
      if (!std::isfinite(v))
        return absl::InvalidArgumentError(absl::StrCat("features[", i, "].values holds a non-finite value"));
    if (dim == 0) dim = f.values_size();
    if (f.values_size() != dim)
      return absl::InvalidArgumentError(absl::StrCat("features[", i, "] has ", f.values_size(),
                                                     " values but features[0] has ", dim,
                                                     "; one encoder version has one dimension"));
  }
  if (request.features_size() == 0) return 0;
  absl::MutexLock lock(&mu_);
  Transaction txn(db_.get());
  RETURN_IF_ERROR(txn.Begin());
  {
    ASSIGN_OR_RETURN(Statement q, db_->Prepare("SELECT dim FROM features WHERE encoder_id = ? AND encoder_version = ? "
                                               "LIMIT 1"));
    q.BindText(1, request.encoder_id());
    q.BindText(2, request.encoder_version());
    ASSIGN_OR_RETURN(bool row, q.Step());
    if (row && q.ColumnInt(0) != dim)
      return absl::InvalidArgumentError(absl::StrCat(
          "features of encoder ", Q(request.encoder_id()), " version ", Q(request.encoder_version()),
          " already stored have dimension ", q.ColumnInt(0), ", these have ", dim,
          "; a changed encoder needs a new encoder_version"));
  }
  const int64_t now = NowNs();
  for (int i = 0; i < request.features_size(); ++i) {
    const v1::FrameFeatures& f = request.features(i);
    ASSIGN_OR_RETURN(bool exists, ExistsId(*db_, "SELECT 1 FROM frames WHERE frame_id = ?", f.frame_id()));
    if (!exists)
      return absl::FailedPreconditionError(
          absl::StrCat("features[", i, "].frame_id: frame ", f.frame_id(), " does not exist"));
    ASSIGN_OR_RETURN(Statement q,
                     db_->Prepare("INSERT INTO features (frame_id, encoder_id, encoder_version, dim, vector, "
                                  "created_ns) VALUES (?, ?, ?, ?, ?, ?) ON CONFLICT (frame_id, encoder_id, "
                                  "encoder_version) DO UPDATE SET dim = excluded.dim, vector = excluded.vector, "
                                  "created_ns = excluded.created_ns"));
    q.BindInt64(1, f.frame_id());
    q.BindText(2, request.encoder_id());
    q.BindText(3, request.encoder_version());
    q.BindInt(4, f.values_size());
    q.BindBlob(5, std::string_view(reinterpret_cast<const char*>(f.values().data()),
                                   sizeof(float) * static_cast<size_t>(f.values_size())));
    q.BindInt64(6, now);
    RETURN_IF_ERROR(q.Run());
  }
  RETURN_IF_ERROR(txn.Commit());
  return request.features_size();
}

absl::StatusOr<v1::GetFeaturesResponse> Store::GetFeatures(const v1::GetFeaturesRequest& request) {
  if (request.encoder_id().empty()) return absl::InvalidArgumentError("get_features.encoder_id is empty");
  if (request.encoder_version().empty()) return absl::InvalidArgumentError("get_features.encoder_version is empty");
  absl::MutexLock lock(&mu_);
  v1::GetFeaturesResponse out;
  for (int64_t id : request.frame_ids()) {
    ASSIGN_OR_RETURN(Statement q, db_->Prepare("SELECT dim, vector FROM features WHERE frame_id = ? AND "
                                               "encoder_id = ? AND encoder_version = ?"));
    q.BindInt64(1, id);
    q.BindText(2, request.encoder_id());
    q.BindText(3, request.encoder_version());
    ASSIGN_OR_RETURN(bool row, q.Step());
    if (!row) {
      out.add_missing_frame_ids(id);
      continue;
    }
    const int dim = q.ColumnInt(0);
    const std::string blob = q.ColumnBlob(1);
    if (blob.size() != sizeof(float) * static_cast<size_t>(dim))
      return absl::DataLossError(absl::StrCat("cached features of frame ", id, " hold ", blob.size(),
                                              " bytes for dimension ", dim));
    auto* f = out.add_features();
    f->set_frame_id(id);
    f->mutable_values()->Resize(dim, 0.0f);
    std::memcpy(f->mutable_values()->mutable_data(), blob.data(), blob.size());
  }
  return out;
}

// ---------------------------------------------------------------------------------------
// Models

absl::StatusOr<v1::ModelInfo> Store::ReadModelInfo(const std::string& version) {
  v1::ModelInfo info;
  {
    ASSIGN_OR_RETURN(Statement q, db_->Prepare("SELECT task, created_ns, active, history, encoder_id, "
                                               "encoder_version, num_concepts, num_nodes, job_id "
                                               "FROM models WHERE model_version = ?"));
    q.BindText(1, version);
    ASSIGN_OR_RETURN(bool row, q.Step());
    if (!row) return absl::NotFoundError(absl::StrCat("model ", Q(version), " not found"));
    info.set_model_version(version);
    info.set_task(q.ColumnText(0));
    SetTime(q.ColumnInt64(1), info.mutable_created());
    info.set_active(q.ColumnBool(2));
    info.set_history(q.ColumnBool(3));
    info.set_encoder_id(q.ColumnText(4));
    info.set_encoder_version(q.ColumnText(5));
    info.set_num_concepts(q.ColumnInt(6));
    info.set_num_nodes(q.ColumnInt(7));
    info.set_job_id(q.ColumnText(8));
  }
  ASSIGN_OR_RETURN(Statement m, db_->Prepare("SELECT name, value FROM model_metrics WHERE model_version = ?"));
  m.BindText(1, version);
  while (true) {
    ASSIGN_OR_RETURN(bool row, m.Step());
    if (!row) break;
    (*info.mutable_metrics())[m.ColumnText(0)] = m.ColumnDouble(1);
  }
  return info;
}

absl::Status Store::ActivateLocked(const std::string& version, const std::string& task) {
  {
    ASSIGN_OR_RETURN(Statement off, db_->Prepare("UPDATE models SET active = 0 WHERE task = ? AND active = 1 AND "
                                                 "model_version <> ?"));
    off.BindText(1, task);
    off.BindText(2, version);
    RETURN_IF_ERROR(off.Run());
  }
  ASSIGN_OR_RETURN(Statement on, db_->Prepare("UPDATE models SET active = 1 WHERE model_version = ?"));
  on.BindText(1, version);
  return on.Run();
}

absl::StatusOr<v1::ModelInfo> Store::PutModel(const v1::ModelInfo& info_in, const v1::ModelFile& model_in,
                                              bool activate) {
  if (absl::Status s = model::ValidateModelFile(model_in); !s.ok())
    return absl::InvalidArgumentError(absl::StrCat("model: ", s.message()));
  v1::ModelInfo info = info_in;
  v1::ModelFile model = model_in;
  const std::string& file_task = model.concept_set().task();
  if (info.task().empty()) info.set_task(file_task);
  if (info.task().empty())
    return absl::InvalidArgumentError("info.task is empty and so is the model's concept_set.task");
  if (!file_task.empty() && file_task != info.task())
    return absl::InvalidArgumentError(absl::StrCat("info.task ", Q(info.task()), " differs from the model's concept_set.task ",
                                                   Q(file_task)));
  if (info.model_version().empty()) info.set_model_version(model.model_version());
  if (!model.model_version().empty() && model.model_version() != info.model_version())
    return absl::InvalidArgumentError(absl::StrCat("info.model_version ", Q(info.model_version()),
                                                   " differs from the model's model_version ", Q(model.model_version())));
  info.set_history(model.history());
  if (info.encoder_id().empty()) info.set_encoder_id(model.encoder().id());
  if (info.encoder_version().empty()) info.set_encoder_version(model.encoder().version());
  info.set_num_concepts(model.concept_set().names_size());
  info.set_num_nodes(model.tree().children_left_size());
  if (info.metrics().empty()) *info.mutable_metrics() = model.training().metrics();
  for (const auto& [name, value] : info.metrics()) {
    if (name.empty()) return absl::InvalidArgumentError("info.metrics has an empty name");
    if (std::isnan(value)) return absl::InvalidArgumentError(absl::StrCat("info.metrics[", Q(name), "] is NaN"));
  }
  if (!info.has_created()) SetTime(NowNs(), info.mutable_created());
  info.set_active(false);

  absl::MutexLock lock(&mu_);
  Transaction txn(db_.get());
  RETURN_IF_ERROR(txn.Begin());
  RETURN_IF_ERROR(EnsureTask(info.task()));
  if (info.model_version().empty()) {
    ASSIGN_OR_RETURN(Statement c, db_->Prepare("SELECT count(*) FROM models WHERE task = ?"));
    c.BindText(1, info.task());
    RETURN_IF_ERROR(c.Step().status());
    for (int64_t n = c.ColumnInt64(0) + 1;; ++n) {
      const std::string candidate = absl::StrCat(info.task(), "-", n);
      ASSIGN_OR_RETURN(bool taken, Exists(*db_, "SELECT 1 FROM models WHERE model_version = ?", candidate));
      if (!taken) {
        info.set_model_version(candidate);
        break;
      }
    }
  } else {
    ASSIGN_OR_RETURN(bool taken, Exists(*db_, "SELECT 1 FROM models WHERE model_version = ?", info.model_version()));
    if (taken)
      return absl::AlreadyExistsError(absl::StrCat("model version ", Q(info.model_version()),
                                                   " already exists; versions are immutable (leave it empty to get "
                                                   "the next one)"));
  }
  model.set_model_version(info.model_version());
  {
    ASSIGN_OR_RETURN(Statement q,
                     db_->Prepare("INSERT INTO models (model_version, task, created_ns, active, history, encoder_id, "
                                  "encoder_version, num_concepts, num_nodes, job_id, concept_set_version, model_file) "
                                  "VALUES (?, ?, ?, 0, ?, ?, ?, ?, ?, ?, ?, ?)"));
    q.BindText(1, info.model_version());
    q.BindText(2, info.task());
    q.BindInt64(3, ToNs(info.created()));
    q.BindBool(4, info.history());
    q.BindText(5, info.encoder_id());
    q.BindText(6, info.encoder_version());
    q.BindInt(7, info.num_concepts());
    q.BindInt(8, info.num_nodes());
    q.BindText(9, info.job_id());
    q.BindInt(10, model.concept_set().version());
    q.BindBlob(11, model::SerializeModelFile(model));
    RETURN_IF_ERROR(q.Run());
  }
  for (const auto& [name, value] : info.metrics()) {
    ASSIGN_OR_RETURN(Statement q, db_->Prepare("INSERT INTO model_metrics (model_version, name, value) VALUES (?, ?, ?)"));
    q.BindText(1, info.model_version());
    q.BindText(2, name);
    q.BindDouble(3, value);
    RETURN_IF_ERROR(q.Run());
  }
  if (activate) {
    RETURN_IF_ERROR(ActivateLocked(info.model_version(), info.task()));
    info.set_active(true);
  }
  RETURN_IF_ERROR(txn.Commit());
  return info;
}

absl::StatusOr<v1::GetModelResponse> Store::GetModel(const std::string& version) {
  if (version.empty()) return absl::InvalidArgumentError("model_version is empty");
  absl::MutexLock lock(&mu_);
  v1::GetModelResponse out;
  ASSIGN_OR_RETURN(*out.mutable_info(), ReadModelInfo(version));
  ASSIGN_OR_RETURN(Statement q, db_->Prepare("SELECT model_file FROM models WHERE model_version = ?"));
  q.BindText(1, version);
  RETURN_IF_ERROR(q.Step().status());
  ASSIGN_OR_RETURN(*out.mutable_model(),
                   model::ParseModelFile(q.ColumnBlob(0), absl::StrCat("stored model ", Q(version))));
  return out;
}

absl::StatusOr<v1::GetModelResponse> Store::GetActiveModel(const std::string& task) {
  if (task.empty()) return absl::InvalidArgumentError("task is empty");
  std::string version;
  {
    absl::MutexLock lock(&mu_);
    ASSIGN_OR_RETURN(Statement q, db_->Prepare("SELECT model_version FROM models WHERE task = ? AND active = 1"));
    q.BindText(1, task);
    ASSIGN_OR_RETURN(bool row, q.Step());
    if (!row)
      return absl::NotFoundError(
          absl::StrCat("task ", Q(task), " has no active model; register one and activate it (ActivateModel)"));
    version = q.ColumnText(0);
  }
  // A concurrent activation between the two reads returns the newly active model's
  // predecessor, which was active a moment ago: acceptable for a read.
  return GetModel(version);
}

absl::StatusOr<std::vector<v1::ModelInfo>> Store::ListModels(const std::string& task) {
  absl::MutexLock lock(&mu_);
  std::vector<std::string> versions;
  {
    ASSIGN_OR_RETURN(Statement q, db_->Prepare(task.empty() ? "SELECT model_version FROM models "
                                                              "ORDER BY created_ns DESC, rowid DESC"
                                                            : "SELECT model_version FROM models WHERE task = ? "
                                                              "ORDER BY created_ns DESC, rowid DESC"));
    if (!task.empty()) q.BindText(1, task);
    while (true) {
      ASSIGN_OR_RETURN(bool row, q.Step());
      if (!row) break;
      versions.push_back(q.ColumnText(0));
    }
  }
  std::vector<v1::ModelInfo> out;
  for (const std::string& v : versions) {
    ASSIGN_OR_RETURN(v1::ModelInfo info, ReadModelInfo(v));
    out.push_back(std::move(info));
  }
  return out;
}

absl::StatusOr<v1::ModelInfo> Store::ActivateModel(const std::string& version) {
  if (version.empty()) return absl::InvalidArgumentError("model_version is empty");
  absl::MutexLock lock(&mu_);
  Transaction txn(db_.get());
  RETURN_IF_ERROR(txn.Begin());
  ASSIGN_OR_RETURN(v1::ModelInfo info, ReadModelInfo(version));
  RETURN_IF_ERROR(ActivateLocked(version, info.task()));
  RETURN_IF_ERROR(txn.Commit());
  info.set_active(true);
  return info;
}

// ---------------------------------------------------------------------------------------
// Decisions

absl::StatusOr<v1::Decision> Store::ReadDecision(const std::string& id) {
  ASSIGN_OR_RETURN(Statement q,
                   db_->Prepare(absl::StrCat("SELECT ", kDecisionColumns, " FROM decisions d WHERE d.decision_id = ?")));
  q.BindText(1, id);
  ASSIGN_OR_RETURN(bool row, q.Step());
  if (!row) return absl::NotFoundError(absl::StrCat("decision ", Q(id), " not found"));
  ASSIGN_OR_RETURN(v1::Decision d, DecisionFromRow(q));
  RETURN_IF_ERROR(FillLeafDistribution(*db_, &d));
  return d;
}

absl::Status Store::RequireDecision(const std::string& id, const char* field) {
  ASSIGN_OR_RETURN(bool exists, Exists(*db_, "SELECT 1 FROM decisions WHERE decision_id = ?", id));
  if (!exists)
    return absl::FailedPreconditionError(absl::StrCat(field, ": decision ", Q(id), " does not exist"));
  return absl::OkStatus();
}

absl::StatusOr<v1::Decision> Store::PutDecision(const v1::Decision& in) {
  if (in.model_version().empty()) return absl::InvalidArgumentError("decision.model_version is empty");
  if (in.skill().empty()) return absl::InvalidArgumentError("decision.skill is empty");
  if (in.frame_id() < 0)
    return absl::InvalidArgumentError(absl::StrCat("decision.frame_id must be >= 0 (0 = none), got ", in.frame_id()));
  if (std::string e = ValidatePathSteps(in.path(), "decision.path"); !e.empty()) return absl::InvalidArgumentError(e);
  for (int i = 0; i < in.leaf_distribution_size(); ++i)
    if (in.leaf_distribution(i).skill().empty())
      return absl::InvalidArgumentError(absl::StrCat("decision.leaf_distribution[", i, "].skill is empty"));

  absl::MutexLock lock(&mu_);
  v1::Decision d = in;
  if (d.decision_id().empty()) d.set_decision_id(NewUuid());
  if (!d.has_time()) SetTime(NowNs(), d.mutable_time());
  d.set_intervened(false);

  Transaction txn(db_.get());
  RETURN_IF_ERROR(txn.Begin());
  {
    ASSIGN_OR_RETURN(bool dup, Exists(*db_, "SELECT 1 FROM decisions WHERE decision_id = ?", d.decision_id()));
    if (dup)
      return absl::AlreadyExistsError(
          absl::StrCat("decision ", Q(d.decision_id()), " already exists; decisions are immutable"));
    ASSIGN_OR_RETURN(bool model, Exists(*db_, "SELECT 1 FROM models WHERE model_version = ?", d.model_version()));
    if (!model)
      return absl::FailedPreconditionError(absl::StrCat("decision.model_version: model ", Q(d.model_version()),
                                                        " is not registered in the store (PutModel first)"));
    if (d.frame_id() != 0) {
      ASSIGN_OR_RETURN(bool fr, ExistsId(*db_, "SELECT 1 FROM frames WHERE frame_id = ?", d.frame_id()));
      if (!fr)
        return absl::FailedPreconditionError(
            absl::StrCat("decision.frame_id: frame ", d.frame_id(), " does not exist"));
    }
  }
  {
    ASSIGN_OR_RETURN(Statement q,
                     db_->Prepare("INSERT INTO decisions (decision_id, model_version, episode_id, robot_id, frame_id, "
                                  "step, concepts, previous_concepts, path, skill, min_margin, time_ns, "
                                  "expected_skill) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)"));
    q.BindText(1, d.decision_id());
    q.BindText(2, d.model_version());
    q.BindTextOrNull(3, d.episode_id());
    q.BindText(4, d.robot_id());
    if (d.frame_id() == 0) {
      q.BindNull(5);
    } else {
      q.BindInt64(5, d.frame_id());
    }
    q.BindInt(6, d.step());
    q.BindBlob(7, d.concepts().SerializeAsString());
    q.BindBlob(8, d.previous_concepts().SerializeAsString());
    q.BindBlob(9, d.path().SerializeAsString());
    q.BindText(10, d.skill());
    q.BindDouble(11, d.min_margin());
    q.BindInt64(12, ToNs(d.time()));
    q.BindText(13, d.expected_skill());
    RETURN_IF_ERROR(q.Run());
  }
  for (int i = 0; i < d.path().steps_size(); ++i) {
    const v1::PathStep& s = d.path().steps(i);
    ASSIGN_OR_RETURN(Statement q,
                     db_->Prepare("INSERT INTO decision_path_concepts (decision_id, position, node, feature, "
                                  "concept_name, copy, threshold, value, branch) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?)"));
    q.BindText(1, d.decision_id());
    q.BindInt(2, i);
    q.BindInt(3, s.node());
    q.BindInt(4, s.feature());
    q.BindText(5, s.concept_name());
    q.BindInt(6, s.copy());
    q.BindDouble(7, s.threshold());
    q.BindDouble(8, s.value());
    q.BindInt(9, s.branch());
    RETURN_IF_ERROR(q.Run());
  }
  for (int i = 0; i < d.leaf_distribution_size(); ++i) {
    ASSIGN_OR_RETURN(Statement q, db_->Prepare("INSERT INTO decision_leaf_distribution (decision_id, position, skill, "
                                               "probability) VALUES (?, ?, ?, ?)"));
    q.BindText(1, d.decision_id());
    q.BindInt(2, i);
    q.BindText(3, d.leaf_distribution(i).skill());
    q.BindDouble(4, d.leaf_distribution(i).probability());
    RETURN_IF_ERROR(q.Run());
  }
  RETURN_IF_ERROR(txn.Commit());
  return d;
}

absl::StatusOr<v1::Decision> Store::GetDecision(const std::string& id) {
  if (id.empty()) return absl::InvalidArgumentError("decision_id is empty");
  absl::MutexLock lock(&mu_);
  return ReadDecision(id);
}

absl::Status Store::Audit(const v1::AuditRequest& f, const std::function<absl::Status(const v1::AuditPage&)>& on_page) {
  if (f.page_size() < 0)
    return absl::InvalidArgumentError(absl::StrCat("audit.page_size must be >= 0 (0 = 100), got ", f.page_size()));
  if (f.limit() < 0)
    return absl::InvalidArgumentError(absl::StrCat("audit.limit must be >= 0 (0 = no limit), got ", f.limit()));
  if (f.intervened() < 0 || f.intervened() > 2)
    return absl::InvalidArgumentError(absl::StrCat(
        "audit.intervened must be 0 (any), 1 (only intervened) or 2 (only not intervened), got ", f.intervened()));
  if (f.has_since() && f.has_until() && ToNs(f.since()) > ToNs(f.until()))
    return absl::InvalidArgumentError("audit.since is after audit.until");
  const int page_size = f.page_size() == 0 ? kDefaultAuditPageSize : std::min(f.page_size(), kMaxAuditPageSize);

  // Filters become numbered parameters ?1..?N; the keyset cursor and the limit follow.
  std::string where = " WHERE 1 = 1";
  std::vector<std::variant<int64_t, std::string>> binds;
  auto add = [&](const char* clause, std::variant<int64_t, std::string> value, const char* close = "") {
    binds.push_back(std::move(value));
    absl::StrAppend(&where, " AND ", clause, "?", binds.size(), close);
  };
  if (!f.episode_id().empty()) add("d.episode_id = ", f.episode_id());
  if (!f.robot_id().empty()) add("d.robot_id = ", f.robot_id());
  if (f.has_since()) add("d.time_ns >= ", ToNs(f.since()));
  if (f.has_until()) add("d.time_ns < ", ToNs(f.until()));
  if (!f.model_version().empty()) add("d.model_version = ", f.model_version());
  if (!f.predicted_skill().empty()) add("d.skill = ", f.predicted_skill());
  if (!f.expected_skill().empty()) add("d.expected_skill = ", f.expected_skill());
  if (f.mismatch_only()) absl::StrAppend(&where, " AND d.expected_skill <> '' AND d.expected_skill <> d.skill");
  if (!f.concept_on_path().empty())
    add("EXISTS (SELECT 1 FROM decision_path_concepts p WHERE p.decision_id = d.decision_id AND p.concept_name = ",
        f.concept_on_path(), ")");
  if (f.intervened() == 1) absl::StrAppend(&where, " AND EXISTS (SELECT 1 FROM interventions i WHERE i.decision_id = d.decision_id)");
  if (f.intervened() == 2)
    absl::StrAppend(&where, " AND NOT EXISTS (SELECT 1 FROM interventions i WHERE i.decision_id = d.decision_id)");
  const int n = static_cast<int>(binds.size());
  const std::string first_sql =
      absl::StrCat("SELECT ", kDecisionColumns, " FROM decisions d", where,
                   absl::StrFormat(" ORDER BY d.time_ns, d.decision_id LIMIT ?%d", n + 1));
  const std::string next_sql = absl::StrCat(
      "SELECT ", kDecisionColumns, " FROM decisions d", where,
      absl::StrFormat(" AND (d.time_ns, d.decision_id) > (?%d, ?%d) ORDER BY d.time_ns, d.decision_id LIMIT ?%d",
                      n + 1, n + 2, n + 3));

  int64_t total = 0;
  int64_t cursor_time = 0;
  std::string cursor_id;
  for (int page = 0;; ++page) {
    int64_t want = page_size;
    if (f.limit() > 0) want = std::min<int64_t>(want, f.limit() - total);
    v1::AuditPage out;
    out.set_page(page);
    bool more = false;
    {
      absl::MutexLock lock(&mu_);
      ASSIGN_OR_RETURN(Statement q, db_->Prepare(page == 0 ? first_sql : next_sql));
      for (int i = 0; i < n; ++i) {
        if (const auto* v = std::get_if<int64_t>(&binds[i])) {
          q.BindInt64(i + 1, *v);
        } else {
          q.BindText(i + 1, std::get<std::string>(binds[i]));
        }
      }
      if (page == 0) {
        q.BindInt64(n + 1, want + 1);
      } else {
        q.BindInt64(n + 1, cursor_time);
        q.BindText(n + 2, cursor_id);
        q.BindInt64(n + 3, want + 1);
      }
      while (true) {
        ASSIGN_OR_RETURN(bool row, q.Step());
        if (!row) break;
        if (out.decisions_size() == want) {
          more = true;
          break;
        }
        ASSIGN_OR_RETURN(*out.add_decisions(), DecisionFromRow(q));
      }
      q.Reset();
      for (v1::Decision& d : *out.mutable_decisions()) RETURN_IF_ERROR(FillLeafDistribution(*db_, &d));
    }
    total += out.decisions_size();
    const bool last = !more || (f.limit() > 0 && total >= f.limit());
    out.set_last(last);
    if (!out.decisions().empty()) {
      const v1::Decision& tail = out.decisions(out.decisions_size() - 1);
      cursor_time = ToNs(tail.time());
      cursor_id = tail.decision_id();
    }
    RETURN_IF_ERROR(on_page(out));
    if (last) return absl::OkStatus();
  }
}

// ---------------------------------------------------------------------------------------
// Interventions and overrides

absl::StatusOr<v1::Intervention> Store::PutIntervention(const v1::Intervention& in) {
  if (in.decision_id().empty()) return absl::InvalidArgumentError("intervention.decision_id is empty");
  if (in.edits_size() == 0) return absl::InvalidArgumentError("intervention.edits is empty");
  for (int i = 0; i < in.edits_size(); ++i) {
    const v1::ConceptEdit& e = in.edits(i);
    if (e.concept_name().empty())
      return absl::InvalidArgumentError(absl::StrCat("intervention.edits[", i, "].concept_name is empty"));
    if (!std::isfinite(e.value()))
      return absl::InvalidArgumentError(absl::StrCat("intervention.edits[", i, "].value is not finite"));
  }
  if (std::string e = ValidatePathSteps(in.new_path(), "intervention.new_path"); !e.empty())
    return absl::InvalidArgumentError(e);

  absl::MutexLock lock(&mu_);
  v1::Intervention iv = in;
  if (iv.intervention_id().empty()) iv.set_intervention_id(NewUuid());
  if (!iv.has_time()) SetTime(NowNs(), iv.mutable_time());
  for (v1::ConceptEdit& e : *iv.mutable_edits())
    if (e.copy() == v1::CONCEPT_COPY_UNSPECIFIED) e.set_copy(v1::CONCEPT_COPY_CURRENT);

  Transaction txn(db_.get());
  RETURN_IF_ERROR(txn.Begin());
  RETURN_IF_ERROR(RequireDecision(iv.decision_id(), "intervention.decision_id"));
  {
    ASSIGN_OR_RETURN(bool dup,
                     Exists(*db_, "SELECT 1 FROM interventions WHERE intervention_id = ?", iv.intervention_id()));
    if (dup) return absl::AlreadyExistsError(absl::StrCat("intervention ", Q(iv.intervention_id()), " already exists"));
  }
  {
    ASSIGN_OR_RETURN(Statement q, db_->Prepare("INSERT INTO interventions (intervention_id, decision_id, new_path, "
                                               "new_skill, operator_id, time_ns) VALUES (?, ?, ?, ?, ?, ?)"));
    q.BindText(1, iv.intervention_id());
    q.BindText(2, iv.decision_id());
    q.BindBlob(3, iv.new_path().SerializeAsString());
    q.BindText(4, iv.new_skill());
    q.BindText(5, iv.operator_id());
    q.BindInt64(6, ToNs(iv.time()));
    RETURN_IF_ERROR(q.Run());
  }
  for (int i = 0; i < iv.edits_size(); ++i) {
    ASSIGN_OR_RETURN(Statement q, db_->Prepare("INSERT INTO intervention_edits (intervention_id, position, "
                                               "concept_name, copy, value) VALUES (?, ?, ?, ?, ?)"));
    q.BindText(1, iv.intervention_id());
    q.BindInt(2, i);
    q.BindText(3, iv.edits(i).concept_name());
    q.BindInt(4, iv.edits(i).copy());
    q.BindDouble(5, iv.edits(i).value());
    RETURN_IF_ERROR(q.Run());
  }
  RETURN_IF_ERROR(txn.Commit());
  return iv;
}

absl::StatusOr<std::vector<v1::Intervention>> Store::ListInterventions(const std::string& decision_id) {
  if (decision_id.empty()) return absl::InvalidArgumentError("decision_id is empty");
  absl::MutexLock lock(&mu_);
  ASSIGN_OR_RETURN(bool exists, Exists(*db_, "SELECT 1 FROM decisions WHERE decision_id = ?", decision_id));
  if (!exists) return absl::NotFoundError(absl::StrCat("decision ", Q(decision_id), " not found"));
  std::vector<v1::Intervention> out;
  {
    ASSIGN_OR_RETURN(Statement q, db_->Prepare("SELECT intervention_id, new_path, new_skill, operator_id, time_ns "
                                               "FROM interventions WHERE decision_id = ? ORDER BY time_ns, rowid"));
    q.BindText(1, decision_id);
    while (true) {
      ASSIGN_OR_RETURN(bool row, q.Step());
      if (!row) break;
      v1::Intervention& iv = out.emplace_back();
      iv.set_intervention_id(q.ColumnText(0));
      iv.set_decision_id(decision_id);
      RETURN_IF_ERROR(ParseBlob(q.ColumnBlob(1), iv.mutable_new_path(),
                                absl::StrCat("new path of intervention ", Q(iv.intervention_id()))));
      iv.set_new_skill(q.ColumnText(2));
      iv.set_operator_id(q.ColumnText(3));
      SetTime(q.ColumnInt64(4), iv.mutable_time());
    }
  }
  for (v1::Intervention& iv : out) {
    ASSIGN_OR_RETURN(Statement q, db_->Prepare("SELECT concept_name, copy, value FROM intervention_edits "
                                               "WHERE intervention_id = ? ORDER BY position"));
    q.BindText(1, iv.intervention_id());
    while (true) {
      ASSIGN_OR_RETURN(bool row, q.Step());
      if (!row) break;
      auto* e = iv.add_edits();
      e->set_concept_name(q.ColumnText(0));
      e->set_copy(static_cast<v1::ConceptCopy>(q.ColumnInt(1)));
      e->set_value(q.ColumnDouble(2));
    }
  }
  return out;
}

absl::StatusOr<v1::Override> Store::PutOverride(const v1::Override& in) {
  if (in.decision_id().empty()) return absl::InvalidArgumentError("override.decision_id is empty");
  if (in.skill().empty()) return absl::InvalidArgumentError("override.skill is empty");
  absl::MutexLock lock(&mu_);
  v1::Override ov = in;
  if (ov.override_id().empty()) ov.set_override_id(NewUuid());
  if (!ov.has_time()) SetTime(NowNs(), ov.mutable_time());
  Transaction txn(db_.get());
  RETURN_IF_ERROR(txn.Begin());
  RETURN_IF_ERROR(RequireDecision(ov.decision_id(), "override.decision_id"));
  {
    ASSIGN_OR_RETURN(bool dup, Exists(*db_, "SELECT 1 FROM overrides WHERE override_id = ?", ov.override_id()));
    if (dup) return absl::AlreadyExistsError(absl::StrCat("override ", Q(ov.override_id()), " already exists"));
  }
  {
    ASSIGN_OR_RETURN(Statement q, db_->Prepare("INSERT INTO overrides (override_id, decision_id, skill, reason, "
                                               "operator_id, time_ns) VALUES (?, ?, ?, ?, ?, ?)"));
    q.BindText(1, ov.override_id());
    q.BindText(2, ov.decision_id());
    q.BindText(3, ov.skill());
    q.BindText(4, ov.reason());
    q.BindText(5, ov.operator_id());
    q.BindInt64(6, ToNs(ov.time()));
    RETURN_IF_ERROR(q.Run());
  }
  RETURN_IF_ERROR(txn.Commit());
  return ov;
}

absl::StatusOr<std::vector<v1::Override>> Store::ListOverrides(const std::string& decision_id) {
  if (decision_id.empty()) return absl::InvalidArgumentError("decision_id is empty");
  absl::MutexLock lock(&mu_);
  ASSIGN_OR_RETURN(bool exists, Exists(*db_, "SELECT 1 FROM decisions WHERE decision_id = ?", decision_id));
  if (!exists) return absl::NotFoundError(absl::StrCat("decision ", Q(decision_id), " not found"));
  ASSIGN_OR_RETURN(Statement q, db_->Prepare("SELECT override_id, skill, reason, operator_id, time_ns FROM overrides "
                                             "WHERE decision_id = ? ORDER BY time_ns, rowid"));
  q.BindText(1, decision_id);
  std::vector<v1::Override> out;
  while (true) {
    ASSIGN_OR_RETURN(bool row, q.Step());
    if (!row) break;
    v1::Override& ov = out.emplace_back();
    ov.set_override_id(q.ColumnText(0));
    ov.set_decision_id(decision_id);
    ov.set_skill(q.ColumnText(1));
    ov.set_reason(q.ColumnText(2));
    ov.set_operator_id(q.ColumnText(3));
    SetTime(q.ColumnInt64(4), ov.mutable_time());
  }
  return out;
}

// ---------------------------------------------------------------------------
// Commands

namespace {

bool EndedState(v1::CommandState s) {
  return s == v1::COMMAND_STATE_SUCCEEDED || s == v1::COMMAND_STATE_ABORTED || s == v1::COMMAND_STATE_CANCELED ||
         s == v1::COMMAND_STATE_REJECTED;
}

constexpr char kCommandInsertColumns[] =
    "command_id, decision_id, episode_id, robot_id, step, sequence, skill, state, reason, progress, "
    "task_complete, at_observation_pose, observation_sequence, session_id, sent_ns, ended_ns";
constexpr char kCommandColumns[] =
    "command_id, coalesce(decision_id, ''), episode_id, robot_id, step, sequence, skill, state, reason, progress, "
    "task_complete, at_observation_pose, observation_sequence, session_id, sent_ns, ended_ns";

v1::CommandResult CommandFromRow(const Statement& q) {
  v1::CommandResult c;
  c.set_command_id(q.ColumnText(0));
  c.set_decision_id(q.ColumnText(1));
  c.set_episode_id(q.ColumnText(2));
  c.set_robot_id(q.ColumnText(3));
  c.set_step(static_cast<int32_t>(q.ColumnInt64(4)));
  c.set_sequence(q.ColumnInt64(5));
  c.set_skill(q.ColumnText(6));
  c.set_state(static_cast<v1::CommandState>(q.ColumnInt64(7)));
  c.set_reason(q.ColumnText(8));
  c.set_progress(q.ColumnDouble(9));
  c.set_task_complete(q.ColumnInt64(10) != 0);
  c.set_at_observation_pose(q.ColumnInt64(11) != 0);
  c.set_observation_sequence(q.ColumnInt64(12));
  c.set_session_id(q.ColumnText(13));
  if (q.ColumnInt64(14) != 0) SetTime(q.ColumnInt64(14), c.mutable_sent());
  if (q.ColumnInt64(15) != 0) SetTime(q.ColumnInt64(15), c.mutable_ended());
  return c;
}

}  // namespace

absl::StatusOr<v1::CommandResult> Store::PutCommand(const v1::CommandResult& in) {
  if (in.command_id().empty()) return absl::InvalidArgumentError("command.command_id is empty");
  if (in.skill().empty()) return absl::InvalidArgumentError("command.skill is empty");
  if (in.state() == v1::COMMAND_STATE_UNSPECIFIED || !v1::CommandState_IsValid(in.state()))
    return absl::InvalidArgumentError(absl::StrCat("command ", Q(in.command_id()), ": state is not set"));
  if (!(in.progress() >= 0.0 && in.progress() <= 1.0))
    return absl::InvalidArgumentError(
        absl::StrCat("command ", Q(in.command_id()), ": progress ", in.progress(), " is outside [0, 1]"));
  absl::MutexLock lock(&mu_);
  Transaction txn(db_.get());
  RETURN_IF_ERROR(txn.Begin());
  if (!in.decision_id().empty()) RETURN_IF_ERROR(RequireDecision(in.decision_id(), "command.decision_id"));
  {
    ASSIGN_OR_RETURN(Statement q, db_->Prepare(absl::StrCat("SELECT ", kCommandColumns,
                                                            " FROM commands WHERE command_id = ?")));
    q.BindText(1, in.command_id());
    ASSIGN_OR_RETURN(bool found, q.Step());
    if (found) {
      const v1::CommandResult stored = CommandFromRow(q);
      if (stored.decision_id() != in.decision_id() || stored.skill() != in.skill())
        return absl::FailedPreconditionError(
            absl::StrCat("command ", Q(in.command_id()), " is stored with skill ", Q(stored.skill()),
                         " and decision ", Q(stored.decision_id()), "; a command's skill and decision never change"));
      if (EndedState(stored.state())) {
        if (stored.state() == in.state()) return stored;
        return absl::FailedPreconditionError(
            absl::StrCat("command ", Q(in.command_id()), " already ended as ", v1::CommandState_Name(stored.state()),
                         "; it cannot become ", v1::CommandState_Name(in.state())));
      }
    }
  }
  {
    ASSIGN_OR_RETURN(
        Statement q,
        db_->Prepare(absl::StrCat(
            "INSERT INTO commands (", kCommandInsertColumns,
            ") VALUES (?, nullif(?, ''), ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?) ON CONFLICT (command_id) DO UPDATE "
            "SET episode_id = excluded.episode_id, robot_id = excluded.robot_id, step = excluded.step, "
            "sequence = excluded.sequence, state = excluded.state, reason = excluded.reason, "
            "progress = excluded.progress, task_complete = excluded.task_complete, "
            "at_observation_pose = excluded.at_observation_pose, observation_sequence = excluded.observation_sequence, "
            "session_id = excluded.session_id, sent_ns = excluded.sent_ns, ended_ns = excluded.ended_ns")));
    q.BindText(1, in.command_id());
    q.BindText(2, in.decision_id());
    q.BindText(3, in.episode_id());
    q.BindText(4, in.robot_id());
    q.BindInt64(5, in.step());
    q.BindInt64(6, in.sequence());
    q.BindText(7, in.skill());
    q.BindInt64(8, in.state());
    q.BindText(9, in.reason());
    q.BindDouble(10, in.progress());
    q.BindBool(11, in.task_complete());
    q.BindBool(12, in.at_observation_pose());
    q.BindInt64(13, in.observation_sequence());
    q.BindText(14, in.session_id());
    q.BindInt64(15, in.has_sent() ? ToNs(in.sent()) : 0);
    q.BindInt64(16, in.has_ended() ? ToNs(in.ended()) : 0);
    RETURN_IF_ERROR(q.Run());
  }
  RETURN_IF_ERROR(txn.Commit());
  return in;
}

absl::StatusOr<std::vector<v1::CommandResult>> Store::ListCommands(const std::string& episode_id,
                                                                   const std::string& decision_id) {
  if (episode_id.empty() == decision_id.empty())
    return absl::InvalidArgumentError("set exactly one of episode_id and decision_id");
  absl::MutexLock lock(&mu_);
  ASSIGN_OR_RETURN(Statement q,
                   db_->Prepare(absl::StrCat("SELECT ", kCommandColumns, " FROM commands WHERE ",
                                             episode_id.empty() ? "decision_id" : "episode_id",
                                             " = ? ORDER BY step, sequence, rowid")));
  q.BindText(1, episode_id.empty() ? decision_id : episode_id);
  std::vector<v1::CommandResult> out;
  while (true) {
    ASSIGN_OR_RETURN(bool row, q.Step());
    if (!row) break;
    out.push_back(CommandFromRow(q));
  }
  return out;
}

// ---------------------------------------------------------------------------
// Episode reports

absl::StatusOr<v1::EpisodeReport> Store::PutEpisodeReport(const v1::EpisodeReport& report) {
  if (report.episode_id().empty()) return absl::InvalidArgumentError("report.episode_id is empty");
  if (report.running())
    return absl::FailedPreconditionError(
        absl::StrCat("episode ", Q(report.episode_id()), " is still running; store its report when it ends"));
  if (!(report.completion_rate() >= 0.0 && report.completion_rate() <= 1.0))
    return absl::InvalidArgumentError(absl::StrCat("report of episode ", Q(report.episode_id()), ": completion rate ",
                                                   report.completion_rate(), " is outside [0, 1]"));
  absl::MutexLock lock(&mu_);
  Transaction txn(db_.get());
  RETURN_IF_ERROR(txn.Begin());
  ASSIGN_OR_RETURN(bool exists, Exists(*db_, "SELECT 1 FROM episodes WHERE episode_id = ?", report.episode_id()));
  if (!exists)
    return absl::FailedPreconditionError(
        absl::StrCat("report.episode_id: episode ", Q(report.episode_id()), " does not exist (CreateEpisode first)"));
  {
    ASSIGN_OR_RETURN(Statement q, db_->Prepare("INSERT INTO episode_reports (episode_id, report, mode, completed, "
                                               "completion_rate, end_reason, updated_ns) VALUES (?, ?, ?, ?, ?, ?, ?) "
                                               "ON CONFLICT (episode_id) DO UPDATE SET report = excluded.report, "
                                               "mode = excluded.mode, completed = excluded.completed, "
                                               "completion_rate = excluded.completion_rate, "
                                               "end_reason = excluded.end_reason, updated_ns = excluded.updated_ns"));
    q.BindText(1, report.episode_id());
    q.BindBlob(2, report.SerializeAsString());
    q.BindInt64(3, report.mode());
    q.BindBool(4, report.completed());
    q.BindDouble(5, report.completion_rate());
    q.BindText(6, report.end_reason());
    q.BindInt64(7, NowNs());
    RETURN_IF_ERROR(q.Run());
  }
  RETURN_IF_ERROR(txn.Commit());
  return report;
}

absl::StatusOr<v1::EpisodeReport> Store::GetEpisodeReport(const std::string& episode_id) {
  if (episode_id.empty()) return absl::InvalidArgumentError("episode_id is empty");
  absl::MutexLock lock(&mu_);
  ASSIGN_OR_RETURN(Statement q, db_->Prepare("SELECT report FROM episode_reports WHERE episode_id = ?"));
  q.BindText(1, episode_id);
  ASSIGN_OR_RETURN(bool row, q.Step());
  if (!row) return absl::NotFoundError(absl::StrCat("episode ", Q(episode_id), " has no stored report"));
  v1::EpisodeReport r;
  if (!r.ParseFromString(q.ColumnBlob(0)))
    return absl::DataLossError(absl::StrCat("the stored report of episode ", Q(episode_id), " does not parse"));
  return r;
}

}  // namespace concepttree::store
