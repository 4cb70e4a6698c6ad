#include "common/store/schema.h"

#include "absl/strings/str_cat.h"
#include "absl/time/clock.h"
#include "common/util/status_macros.h"

namespace concepttree::store {
namespace {

// Version 1. Times are nanoseconds since the Unix epoch (INTEGER, 0 = unset). Optional
// references (a frame outside an episode, a decision without a frame) are NULL, so the
// foreign key applies only when set. Serialized protos (BLOB) hold values that are always
// read whole (concept vectors, decision paths, skill libraries, model files); what audits
// filter on is in columns and child tables.
constexpr char kSchemaV1[] = R"sql(
CREATE TABLE tasks (
  task        TEXT PRIMARY KEY NOT NULL CHECK (task <> ''),
  created_ns  INTEGER NOT NULL
);

CREATE TABLE concept_sets (
  concept_set_id INTEGER PRIMARY KEY,
  task           TEXT NOT NULL REFERENCES tasks (task),
  version        INTEGER NOT NULL CHECK (version >= 1),
  frozen         INTEGER NOT NULL DEFAULT 0 CHECK (frozen IN (0, 1)),
  created_ns     INTEGER NOT NULL,
  updated_ns     INTEGER NOT NULL,
  UNIQUE (task, version)
);

CREATE TABLE concepts (
  concept_set_id INTEGER NOT NULL REFERENCES concept_sets (concept_set_id) ON DELETE CASCADE,
  position       INTEGER NOT NULL,
  name           TEXT NOT NULL CHECK (name <> ''),
  description    TEXT NOT NULL DEFAULT '',
  PRIMARY KEY (concept_set_id, position),
  UNIQUE (concept_set_id, name)
);

-- A frozen concept set never changes: the database refuses it too, not only the code.
CREATE TRIGGER concept_sets_frozen_update BEFORE UPDATE ON concept_sets
  WHEN OLD.frozen = 1
  BEGIN SELECT RAISE(ABORT, 'concept set is frozen'); END;
CREATE TRIGGER concept_sets_frozen_delete BEFORE DELETE ON concept_sets
  WHEN OLD.frozen = 1
  BEGIN SELECT RAISE(ABORT, 'concept set is frozen'); END;
CREATE TRIGGER concepts_frozen_insert BEFORE INSERT ON concepts
  WHEN (SELECT frozen FROM concept_sets WHERE concept_set_id = NEW.concept_set_id) = 1
  BEGIN SELECT RAISE(ABORT, 'concept set is frozen'); END;
CREATE TRIGGER concepts_frozen_update BEFORE UPDATE ON concepts
  WHEN (SELECT frozen FROM concept_sets WHERE concept_set_id = OLD.concept_set_id) = 1
  BEGIN SELECT RAISE(ABORT, 'concept set is frozen'); END;
CREATE TRIGGER concepts_frozen_delete BEFORE DELETE ON concepts
  WHEN (SELECT frozen FROM concept_sets WHERE concept_set_id = OLD.concept_set_id) = 1
  BEGIN SELECT RAISE(ABORT, 'concept set is frozen'); END;

-- Replaced whole and read whole: the serialized concepttree.v1.SkillLibrary.
CREATE TABLE skill_libraries (
  task        TEXT PRIMARY KEY NOT NULL REFERENCES tasks (task),
  library     BLOB NOT NULL,
  updated_ns  INTEGER NOT NULL
);

CREATE TABLE episodes (
  episode_id  TEXT PRIMARY KEY NOT NULL CHECK (episode_id <> ''),
  task        TEXT NOT NULL REFERENCES tasks (task),
  split       TEXT NOT NULL DEFAULT '',
  seed        INTEGER NOT NULL DEFAULT 0,   -- uint64 stored bit for bit
  robot_id    TEXT NOT NULL DEFAULT '',
  provenance  TEXT NOT NULL DEFAULT '',
  created_ns  INTEGER NOT NULL
);
CREATE INDEX episodes_by_task ON episodes (task, split, created_ns);

CREATE TABLE episode_steps (
  episode_id  TEXT NOT NULL REFERENCES episodes (episode_id) ON DELETE CASCADE,
  step_index  INTEGER NOT NULL CHECK (step_index >= 0),
  skill       TEXT NOT NULL CHECK (skill <> ''),
  num_frames  INTEGER NOT NULL CHECK (num_frames >= 0),
  PRIMARY KEY (episode_id, step_index)
);

-- image is NULL when the bytes live in <db>.frames/<sha[0:2]>/<sha>.<ext>.
CREATE TABLE frames (
  frame_id          INTEGER PRIMARY KEY AUTOINCREMENT,
  episode_id        TEXT REFERENCES episodes (episode_id),
  robot_id          TEXT NOT NULL DEFAULT '',
  camera_id         TEXT NOT NULL DEFAULT '',
  sequence          INTEGER NOT NULL DEFAULT 0,
  capture_ns        INTEGER NOT NULL DEFAULT 0,
  receive_ns        INTEGER NOT NULL DEFAULT 0,
  encoding          INTEGER NOT NULL CHECK (encoding IN (1, 2, 3)),
  width             INTEGER NOT NULL DEFAULT 0,
  height            INTEGER NOT NULL DEFAULT 0,
  crop_x            INTEGER NOT NULL DEFAULT 0,
  crop_y            INTEGER NOT NULL DEFAULT 0,
  crop_side         INTEGER NOT NULL DEFAULT 0,
  crop_output_size  INTEGER NOT NULL DEFAULT 0,
  step              INTEGER NOT NULL DEFAULT -1,
  window_index      INTEGER NOT NULL DEFAULT -1,
  image_sha256      TEXT NOT NULL CHECK (length(image_sha256) = 64),
  image_size        INTEGER NOT NULL,
  image             BLOB
);
CREATE INDEX frames_by_episode ON frames (episode_id, sequence, frame_id);

CREATE TABLE labels (
  frame_id                  INTEGER NOT NULL REFERENCES frames (frame_id),
  concept_name              TEXT NOT NULL CHECK (concept_name <> ''),
  value                     INTEGER NOT NULL CHECK (value IN (0, 1)),
  annotator                 TEXT NOT NULL CHECK (annotator <> ''),
  model                     TEXT NOT NULL DEFAULT '',
  prompt_version            TEXT NOT NULL DEFAULT '',
  raw_reply                 TEXT NOT NULL DEFAULT '',
  copied_from_window_start  INTEGER NOT NULL DEFAULT 0,
  created_ns                INTEGER NOT NULL,
  PRIMARY KEY (frame_id, concept_name, annotator, model, prompt_version)
);

-- Feature cache: native float32 vectors (little-endian on every supported host).
CREATE TABLE features (
  frame_id         INTEGER NOT NULL REFERENCES frames (frame_id),
  encoder_id       TEXT NOT NULL CHECK (encoder_id <> ''),
  encoder_version  TEXT NOT NULL CHECK (encoder_version <> ''),
  dim              INTEGER NOT NULL CHECK (dim > 0),
  vector           BLOB NOT NULL CHECK (length(vector) = 4 * dim),
  created_ns       INTEGER NOT NULL,
  PRIMARY KEY (frame_id, encoder_id, encoder_version)
);
CREATE INDEX features_by_encoder ON features (encoder_id, encoder_version);

-- model_file: the model-file bytes (common/model/model_file.h: header, checksum,
-- serialized concepttree.v1.ModelFile), byte for byte what `ctree` reads from disk.
CREATE TABLE models (
  model_version        TEXT PRIMARY KEY NOT NULL CHECK (model_version <> ''),
  task                 TEXT NOT NULL REFERENCES tasks (task),
  created_ns           INTEGER NOT NULL,
  active               INTEGER NOT NULL DEFAULT 0 CHECK (active IN (0, 1)),
  history              INTEGER NOT NULL DEFAULT 0,
  encoder_id           TEXT NOT NULL DEFAULT '',
  encoder_version      TEXT NOT NULL DEFAULT '',
  num_concepts         INTEGER NOT NULL DEFAULT 0,
  num_nodes            INTEGER NOT NULL DEFAULT 0,
  job_id               TEXT NOT NULL DEFAULT '',
  concept_set_version  INTEGER NOT NULL DEFAULT 0,
  model_file           BLOB NOT NULL
);
CREATE INDEX models_by_task ON models (task, created_ns);
-- At most one active model per task; ActivateModel switches it in one transaction.
CREATE UNIQUE INDEX models_one_active_per_task ON models (task) WHERE active = 1;

CREATE TABLE model_metrics (
  model_version  TEXT NOT NULL REFERENCES models (model_version) ON DELETE CASCADE,
  name           TEXT NOT NULL,
  value          REAL NOT NULL,
  PRIMARY KEY (model_version, name)
);

-- concepts / previous_concepts: serialized ConceptVector; path: serialized DecisionPath
-- (also exploded into decision_path_concepts for "concept on path" audits).
-- episode_id is the run the policy decided in (its history key). It is not a foreign key:
-- live runs decide before (or without) their episode being stored; audits filter on it and
-- join it to episodes when it is one.
CREATE TABLE decisions (
  decision_id        TEXT PRIMARY KEY NOT NULL CHECK (decision_id <> ''),
  model_version      TEXT NOT NULL REFERENCES models (model_version),
  episode_id         TEXT,
  robot_id           TEXT NOT NULL DEFAULT '',
  frame_id           INTEGER REFERENCES frames (frame_id),
  step               INTEGER NOT NULL DEFAULT -1,
  concepts           BLOB NOT NULL,
  previous_concepts  BLOB NOT NULL,
  path               BLOB NOT NULL,
  skill              TEXT NOT NULL CHECK (skill <> ''),
  min_margin         REAL NOT NULL DEFAULT 0,
  time_ns            INTEGER NOT NULL,
  expected_skill     TEXT NOT NULL DEFAULT ''
);
CREATE INDEX decisions_by_time ON decisions (time_ns, decision_id);
CREATE INDEX decisions_by_episode ON decisions (episode_id, time_ns, decision_id);
CREATE INDEX decisions_by_robot ON decisions (robot_id, time_ns, decision_id);
CREATE INDEX decisions_by_model ON decisions (model_version, time_ns, decision_id);
CREATE INDEX decisions_by_skill ON decisions (skill, time_ns, decision_id);
CREATE INDEX decisions_by_frame ON decisions (frame_id);

CREATE TABLE decision_path_concepts (
  decision_id   TEXT NOT NULL REFERENCES decisions (decision_id) ON DELETE CASCADE,
  position      INTEGER NOT NULL,   -- 0 = root
  node          INTEGER NOT NULL,
  feature       INTEGER NOT NULL,
  concept_name  TEXT NOT NULL,
  copy          INTEGER NOT NULL,   -- ConceptCopy
  threshold     REAL NOT NULL,
  value         REAL NOT NULL,
  branch        INTEGER NOT NULL,   -- Branch
  PRIMARY KEY (decision_id, position)
);
CREATE INDEX decision_path_concepts_by_concept ON decision_path_concepts (concept_name, decision_id);

CREATE TABLE decision_leaf_distribution (
  decision_id  TEXT NOT NULL REFERENCES decisions (decision_id) ON DELETE CASCADE,
  position     INTEGER NOT NULL,
  skill        TEXT NOT NULL,
  probability  REAL NOT NULL,
  PRIMARY KEY (decision_id, position)
);

CREATE TABLE interventions (
  intervention_id  TEXT PRIMARY KEY NOT NULL CHECK (intervention_id <> ''),
  decision_id      TEXT NOT NULL REFERENCES decisions (decision_id),
  new_path         BLOB NOT NULL,     -- serialized DecisionPath
  new_skill        TEXT NOT NULL DEFAULT '',
  operator_id      TEXT NOT NULL DEFAULT '',
  time_ns          INTEGER NOT NULL
);
CREATE INDEX interventions_by_decision ON interventions (decision_id, time_ns);

CREATE TABLE intervention_edits (
  intervention_id  TEXT NOT NULL REFERENCES interventions (intervention_id) ON DELETE CASCADE,
  position         INTEGER NOT NULL,
  concept_name     TEXT NOT NULL CHECK (concept_name <> ''),
  copy             INTEGER NOT NULL,   -- ConceptCopy
  value            REAL NOT NULL,
  PRIMARY KEY (intervention_id, position)
);

CREATE TABLE overrides (
  override_id  TEXT PRIMARY KEY NOT NULL CHECK (override_id <> ''),
  decision_id  TEXT NOT NULL REFERENCES decisions (decision_id),
  skill        TEXT NOT NULL CHECK (skill <> ''),
  reason       TEXT NOT NULL DEFAULT '',
  operator_id  TEXT NOT NULL DEFAULT '',
  time_ns      INTEGER NOT NULL
);
CREATE INDEX overrides_by_decision ON overrides (decision_id, time_ns);
)sql";

// Version 2: the gateway's skill commands and their outcomes, linked to the decision that
// chose them (NULL for record-mode commands, which follow the expert sequence). state is a
// concepttree.v1.CommandState value.
constexpr char kSchemaV2[] = R"sql(
CREATE TABLE commands (
  command_id            TEXT PRIMARY KEY NOT NULL CHECK (command_id <> ''),
  decision_id           TEXT REFERENCES decisions (decision_id),
  episode_id            TEXT NOT NULL DEFAULT '',
  robot_id              TEXT NOT NULL DEFAULT '',
  step                  INTEGER NOT NULL DEFAULT -1,
  sequence              INTEGER NOT NULL DEFAULT 0,
  skill                 TEXT NOT NULL CHECK (skill <> ''),
  state                 INTEGER NOT NULL CHECK (state > 0),
  reason                TEXT NOT NULL DEFAULT '',
  progress              REAL NOT NULL DEFAULT 0,
  task_complete         INTEGER NOT NULL DEFAULT 0,
  at_observation_pose   INTEGER NOT NULL DEFAULT 0,
  observation_sequence  INTEGER NOT NULL DEFAULT 0,
  session_id            TEXT NOT NULL DEFAULT '',
  sent_ns               INTEGER NOT NULL DEFAULT 0,
  ended_ns              INTEGER NOT NULL DEFAULT 0
);
CREATE INDEX commands_by_episode ON commands (episode_id, step, sequence);
CREATE INDEX commands_by_decision ON commands (decision_id);
)sql";

// Version 3: the final report of each episode run through the gateway (report is a
// serialized concepttree.v1.EpisodeReport; the columns beside it are for queries).
constexpr char kSchemaV3[] = R"sql(
CREATE TABLE episode_reports (
  episode_id       TEXT PRIMARY KEY NOT NULL REFERENCES episodes (episode_id),
  report           BLOB NOT NULL,
  mode             INTEGER NOT NULL DEFAULT 0,
  completed        INTEGER NOT NULL DEFAULT 0,
  completion_rate  REAL NOT NULL DEFAULT 0,
  end_reason       TEXT NOT NULL DEFAULT '',
  updated_ns       INTEGER NOT NULL
);
)sql";

constexpr char kSchemaV4[] = R"sql(
CREATE TABLE counterfactuals (
  counterfactual_id  TEXT PRIMARY KEY NOT NULL CHECK (counterfactual_id <> ''),
  decision_id        TEXT NOT NULL REFERENCES decisions (decision_id),
  skill              TEXT NOT NULL CHECK (skill <> ''),
  record             BLOB NOT NULL,     -- serialized Counterfactual
  time_ns            INTEGER NOT NULL
);
CREATE INDEX counterfactuals_by_decision ON counterfactuals (decision_id, time_ns);
)sql";

constexpr char kSchemaV5[] = R"sql(
CREATE TABLE label_answers (
  answer_id            TEXT PRIMARY KEY NOT NULL CHECK (answer_id <> ''),
  episode_id           TEXT NOT NULL REFERENCES episodes (episode_id),
  step                 INTEGER NOT NULL CHECK (step >= 0),
  frame_id             INTEGER NOT NULL REFERENCES frames (frame_id),
  annotator            TEXT NOT NULL CHECK (annotator <> ''),
  task                 TEXT NOT NULL,
  image_sha256         TEXT NOT NULL CHECK (length(image_sha256) = 64),
  concept_set_version  INTEGER NOT NULL CHECK (concept_set_version >= 1),
  model                TEXT NOT NULL CHECK (model <> ''),
  prompt_version       TEXT NOT NULL CHECK (prompt_version <> ''),
  ok                   INTEGER NOT NULL CHECK (ok IN (0, 1)),
  record               BLOB NOT NULL,     -- serialized LabelAnswer
  time_ns              INTEGER NOT NULL
);
-- One valid answer per window and annotator (per concept-set version): "no window asked twice".
CREATE UNIQUE INDEX label_answers_one_per_window ON label_answers (episode_id, step, annotator, concept_set_version)
  WHERE ok = 1;
CREATE INDEX label_answers_by_image ON label_answers (task, image_sha256, concept_set_version, model, prompt_version)
  WHERE ok = 1;
CREATE INDEX label_answers_by_episode ON label_answers (episode_id, annotator, time_ns);
)sql";

// Version 6: a decision names its camera frame by stream coordinates (camera, sequence) so
// that it need not wait for ingest to store the frame: the store links decision and frame
// (frame_id) when the second of the two arrives.
constexpr char kSchemaV6[] = R"sql(
ALTER TABLE decisions ADD COLUMN camera_id TEXT NOT NULL DEFAULT '';
ALTER TABLE decisions ADD COLUMN frame_sequence INTEGER NOT NULL DEFAULT -1;
CREATE INDEX decisions_awaiting_frame ON decisions (episode_id, robot_id, camera_id, frame_sequence)
  WHERE frame_id IS NULL;
)sql";

constexpr char kCreateVersionTable[] = R"sql(
CREATE TABLE IF NOT EXISTS schema_version (
  version      INTEGER PRIMARY KEY NOT NULL,
  description  TEXT NOT NULL,
  applied_ns   INTEGER NOT NULL
)
)sql";

absl::StatusOr<bool> HasTable(Database& db, const std::string& name) {
  ASSIGN_OR_RETURN(Statement q, db.Prepare("SELECT 1 FROM sqlite_schema WHERE type = 'table' AND name = ?"));
  q.BindText(1, name);
  return q.Step();
}

}  // namespace

const std::vector<Migration>& StoreMigrations() {
  static const std::vector<Migration>* migrations = new std::vector<Migration>{
      {1,
       "tasks, concept sets, skill libraries, episodes, frames, labels, features, models, decisions, "
       "interventions, overrides",
       kSchemaV1},
      {2, "skill commands and their outcomes", kSchemaV2},
      {3, "episode reports", kSchemaV3},
      {4, "counterfactuals", kSchemaV4},
      {5, "VLM label answers", kSchemaV5},
      {6, "decisions linked to their frame by camera and sequence", kSchemaV6},
  };
  return *migrations;
}

absl::StatusOr<int> SchemaVersion(Database& db) {
  ASSIGN_OR_RETURN(bool has_table, HasTable(db, "schema_version"));
  if (!has_table) return 0;
  ASSIGN_OR_RETURN(Statement q, db.Prepare("SELECT coalesce(max(version), 0) FROM schema_version"));
  ASSIGN_OR_RETURN(bool row, q.Step());
  return row ? q.ColumnInt(0) : 0;
}

absl::Status ApplyMigrations(Database& db, const std::vector<Migration>& migrations) {
  for (size_t i = 0; i < migrations.size(); ++i) {
    if (migrations[i].version != static_cast<int>(i) + 1)
      return absl::InvalidArgumentError(absl::StrCat("migration #", i, " has version ", migrations[i].version,
                                                     "; versions must run 1, 2, 3, ... without gaps"));
  }
  const int known = static_cast<int>(migrations.size());

  ASSIGN_OR_RETURN(bool has_version_table, HasTable(db, "schema_version"));
  if (!has_version_table) {
    ASSIGN_OR_RETURN(Statement q, db.Prepare("SELECT name FROM sqlite_schema WHERE type = 'table' LIMIT 1"));
    ASSIGN_OR_RETURN(bool any, q.Step());
    if (any)
      return absl::FailedPreconditionError(
          absl::StrCat("the database holds tables (e.g. '", q.ColumnText(0),
                       "') but no schema_version table: it is not a ConceptTree store; point --db at a new or "
                       "existing store file"));
  }

  ASSIGN_OR_RETURN(int current, SchemaVersion(db));
  if (current > known)
    return absl::FailedPreconditionError(absl::StrCat(
        "the database has schema version ", current, " but this build knows versions up to ", known,
        "; it was written by a newer ConceptTree — upgrade this binary (the database is left untouched)"));

  for (int v = current + 1; v <= known; ++v) {
    const Migration& m = migrations[v - 1];
    Transaction txn(&db);
    RETURN_IF_ERROR(txn.Begin());
    RETURN_IF_ERROR(db.Execute(kCreateVersionTable));
    if (absl::Status s = db.Execute(m.sql); !s.ok())
      return absl::Status(s.code(), absl::StrCat("migration to schema version ", v, " failed: ", s.message()));
    ASSIGN_OR_RETURN(Statement ins,
                     db.Prepare("INSERT INTO schema_version (version, description, applied_ns) VALUES (?, ?, ?)"));
    ins.BindInt(1, v);
    ins.BindText(2, m.description);
    ins.BindInt64(3, absl::ToUnixNanos(absl::Now()));
    RETURN_IF_ERROR(ins.Run());
    RETURN_IF_ERROR(txn.Commit());
  }
  return absl::OkStatus();
}

}  // namespace concepttree::store
