// The annotation store: one SQLite database of tasks, concept sets, skill libraries,
// episodes, frames, VLM labels, cached encoder features, models, decisions, interventions
// and operator overrides, behind typed methods that take and return the concepttree.v1
// domain messages (Frame, Episode, Label, Decision, ModelInfo, …) and, where the RPC
// message is only an envelope, the plain types of store_types.h (FrameQuery, FeatureKey,
// FrameFeatureVector, FeatureLookup, AuditQuery, AuditPage). No gRPC here: services/store/ translates its requests.
// docs/STORE.md describes the schema and the error conventions.
//
//   StoreOptions opt;
//   opt.database.path = "/var/lib/concepttree/store.db";   // or ":memory:" in tests
//   ASSIGN_OR_RETURN(std::unique_ptr<Store> store, Store::Open(opt));
//   ASSIGN_OR_RETURN(v1::Episode ep, store->ImportEpisodeDir("/data/ep-0001", "", "panda-1"));
//   ASSIGN_OR_RETURN(v1::ModelInfo info, store->PutModel(info_in, model_file, /*activate=*/true));
//   ASSIGN_OR_RETURN(v1::Decision d, store->PutDecision(decision));
//   AuditQuery q{.concept_on_path = "fridge_door_open"};
//   RETURN_IF_ERROR(store->Audit(q, [](const AuditPage& page) { ...; return absl::OkStatus(); }));
//
// Durability: every write method commits its transaction before it returns OK, so a caller
// (the gRPC service) acknowledges only committed data. A failed write leaves nothing behind.
//
// Errors: bad arguments → INVALID_ARGUMENT naming the field; a read of a missing row →
// NOT_FOUND; a write that refers to a missing parent row (the episode of a frame, the frame
// of a label, the model or frame of a decision, the decision of an intervention) →
// FAILED_PRECONDITION naming it (a decision's episode_id is the run it was made in and need
// not be a stored episode); a duplicate id → ALREADY_EXISTS; changing a frozen concept set →
// FAILED_PRECONDITION; a database newer than this code → FAILED_PRECONDITION; an image file
// that is missing or fails its SHA-256 → DATA_LOSS.
//
// Frame images are stored content-addressed by SHA-256 as files beside the database
// (<db>.frames/<sha[0:2]>/<sha>.<png|jpg|rgb>), written before the row commits and removed
// again when the transaction fails; for ":memory:" (or frames_in_database) they are BLOBs.
//
// Thread-safety: thread-safe. One mutex serialises every call on the single SQLite
// connection (SQLite writes are serial anyway). Audit and ListFrames release the mutex
// between pages and invoke their callback without holding it, so a slow reader does not
// block writers; rows committed meanwhile may appear in later pages. ImportEpisodeDir holds
// the mutex for the whole import (one transaction).
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/functional/function_ref.h"
#include "absl/synchronization/mutex.h"
#include "absl/time/time.h"
#include "common/store/database.h"
#include "common/store/store_types.h"
#include "concepttree/v1/common.pb.h"
#include "concepttree/v1/model.pb.h"
#include "concepttree/v1/store.pb.h"

namespace concepttree::recording {
struct TaskVocabulary;  // common/recording/episode_dir.h
}  // namespace concepttree::recording

namespace concepttree::store {

class NewFileSet;

struct StoreOptions {
  DatabaseOptions database;
  // Keep frame images as BLOBs in the database instead of files beside it. Always the case
  // for ":memory:".
  bool frames_in_database = false;
  // Time source for created / stored times and for decisions that carry none (tests inject
  // a fixed clock). Default: absl::Now.
  std::function<absl::Time()> clock;
  // PRAGMA integrity_check when a database file is opened; a damaged one is refused.
  bool check_integrity = true;
};

// One class over every aggregate; the implementation is split by aggregate (the file named
// at each group below). Shared internals: store_internal.h.
class Store {
 public:
  // --- Opening (store.cc). Opens the database, applies pending migrations and refuses a
  // schema newer than this code knows (FAILED_PRECONDITION).
  static absl::StatusOr<std::unique_ptr<Store>> Open(StoreOptions options);
  ~Store();
  Store(const Store&) = delete;
  Store& operator=(const Store&) = delete;

  // A consistent copy of the database at `path` (SQLite's online backup API; the store keeps
  // serving). Frame files beside the database are not part of it (docs/STORE.md "Backup").
  absl::Status Backup(const std::string& path);

  // Directory of the content-addressed frame files ("" when images are BLOBs).
  const std::string& frames_dir() const { return frames_dir_; }

  // Commits made at synchronous = FULL so far: every command, decision, intervention,
  // counterfactual, override and episode report, and every write under --sync_full (tests).
  int64_t FullSyncCommits();

  // --- Tasks (store.cc): created implicitly by the first concept set / library / episode /
  // model.
  absl::StatusOr<std::vector<std::string>> ListTasks();

  // --- Concept sets (concept_sets.cc). Version 0 assigns the next version; an explicit
  // version creates that version or replaces an unfrozen one; a frozen one is immutable
  // (FAILED_PRECONDITION). `frozen = true` in the set freezes it as it is stored.
  absl::StatusOr<v1::ConceptSet> PutConceptSet(const v1::ConceptSet& set);
  // version 0 = the latest.
  absl::StatusOr<v1::ConceptSet> GetConceptSet(const std::string& task, int version);
  // Oldest first; empty when the task has none.
  absl::StatusOr<std::vector<v1::ConceptSet>> ListConceptSets(const std::string& task);
  // Idempotent. version 0 = the latest.
  absl::StatusOr<v1::ConceptSet> FreezeConceptSet(const std::string& task, int version);

  // --- Skill libraries (concept_sets.cc): one per task, replaced whole.
  absl::StatusOr<v1::SkillLibrary> PutSkillLibrary(const v1::SkillLibrary& library);
  absl::StatusOr<v1::SkillLibrary> GetSkillLibrary(const std::string& task);

  // --- Episodes (episodes.cc; the import in episode_import.cc).
  // Creates an empty episode (frames arrive with PutFrame). Steps must be numbered 0..n-1.
  absl::StatusOr<v1::Episode> CreateEpisode(const v1::Episode& episode);
  absl::StatusOr<v1::Episode> GetEpisode(const std::string& episode_id);
  // Oldest first; empty filters match everything.
  absl::StatusOr<std::vector<v1::Episode>> ListEpisodes(const std::string& task, const std::string& split);
  // Imports an episode directory (docs/EPISODE_FORMAT.md) in one transaction: the episode,
  // its steps, every frame and the labels in episode.json, or nothing at all (no rows, no
  // new image files) when anything is wrong. Empty `episode_id` derives it from the
  // directory name. Errors name the file and the field. The task must be stored first (its
  // concept set and skill library; FAILED_PRECONDITION otherwise), and the episode's
  // concepts are its latest concept set's, in order.
  absl::StatusOr<v1::Episode> ImportEpisodeDir(const std::string& path, const std::string& episode_id,
                                               const std::string& robot_id);

  // --- Frames (episodes.cc).
  // Stores the frame and returns its metadata with frame_id set; the image bytes are not
  // echoed back (GetFrame returns them). An episode_id must name an existing episode.
  absl::StatusOr<v1::Frame> PutFrame(const v1::Frame& frame);
  // The frame with its image (re-checked against its SHA-256).
  absl::StatusOr<v1::Frame> GetFrame(int64_t frame_id);
  // The frames `query` selects (store_types.h) in (sequence, frame_id) order, one callback
  // per frame, fetched in batches; a non-OK status from the callback stops the listing and
  // is returned. NOT_FOUND for an unknown episode.
  absl::Status ListFrames(const FrameQuery& query, const std::function<absl::Status(const v1::Frame&)>& on_frame);

  // --- Labels (labels_features.cc). A label is keyed by (frame, concept, annotator, model,
  // prompt version); storing the same key again replaces it. All or nothing; returns the
  // number stored. Errors name the element ("labels[3].value must be 0 or 1, got 2").
  absl::StatusOr<int> PutLabels(const std::vector<v1::Label>& labels);
  // Labels of the episode's frames, by frame then concept; empty annotator = all.
  absl::StatusOr<std::vector<v1::Label>> ListLabels(const std::string& episode_id, const std::string& annotator);

  // --- VLM label answers (label_answers.cc): one per (episode, window, annotator, concept-set
  // version) when valid, any number of failed ones. A valid answer writes the window's labels
  // in the same transaction (its first frame labelled, the others copied); ALREADY_EXISTS when
  // the window has a valid answer. FindLabelAnswer: the earliest valid answer with the cache
  // key, nullopt when none. ListLabelAnswers: NOT_FOUND for an unknown episode.
  absl::StatusOr<v1::LabelAnswer> PutLabelAnswer(const v1::LabelAnswer& answer);
  absl::StatusOr<std::optional<v1::LabelAnswer>> FindLabelAnswer(const LabelAnswerKey& key);
  absl::StatusOr<std::vector<v1::LabelAnswer>> ListLabelAnswers(const std::string& episode_id,
                                                                const std::string& annotator);

  // --- Feature cache (labels_features.cc): frame × encoder id × encoder version → float32
  // vector. Storing an existing key replaces it; every vector of one encoder version has the
  // same dimension. All or nothing; returns the number stored.
  absl::StatusOr<int> PutFeatures(const FeatureKey& encoder, const std::vector<FrameFeatureVector>& features);
  // Found features in request order, and the requested frames that have none.
  absl::StatusOr<FeatureLookup> GetFeatures(const FeatureKey& encoder, const std::vector<int64_t>& frame_ids);

  // --- Models (models.cc). PutModel validates the model file, fills the info from it where
  // unset (task, version, history, encoder, sizes, metrics), assigns "<task>-<n>" when no
  // version is given, and activates it in the same transaction when asked. Versions are
  // immutable.
  absl::StatusOr<v1::ModelInfo> PutModel(const v1::ModelInfo& info, const v1::ModelFile& model, bool activate);
  absl::StatusOr<v1::GetModelResponse> GetModel(const std::string& model_version);
  // NOT_FOUND when the task has no active model.
  absl::StatusOr<v1::GetModelResponse> GetActiveModel(const std::string& task);
  // Newest first; empty task = all tasks.
  absl::StatusOr<std::vector<v1::ModelInfo>> ListModels(const std::string& task);
  // Deactivates the task's current model and activates this one in one transaction, so
  // exactly one model per task is active at any time after the first activation.
  absl::StatusOr<v1::ModelInfo> ActivateModel(const std::string& model_version);

  // --- Decisions (decisions.cc; Audit in audit.cc). PutDecision assigns a UUID when
  // decision_id is empty and the store's time when `time` is unset; `intervened` is derived
  // from the interventions table.
  absl::StatusOr<v1::Decision> PutDecision(const v1::Decision& decision);
  absl::StatusOr<v1::Decision> GetDecision(const std::string& decision_id);
  // Decisions matching `filter` (every set member), ordered by (time, decision_id),
  // delivered page by page (page_size default 100, at most 1000; `limit` caps the total).
  // Always at least one page; the final one has last = true. A non-OK status from
  // `on_page` stops the query and is returned.
  absl::Status Audit(const AuditQuery& filter, const std::function<absl::Status(const AuditPage&)>& on_page);

  // --- Interventions and operator overrides (decisions.cc).
  // Stores an intervention on an existing decision (UUID assigned when empty).
  absl::StatusOr<v1::Intervention> PutIntervention(const v1::Intervention& intervention);
  // Oldest first; NOT_FOUND for an unknown decision.
  absl::StatusOr<std::vector<v1::Intervention>> ListInterventions(const std::string& decision_id);
  // Counterfactuals (decisions.cc): stored whole, linked to an existing decision
  // (FAILED_PRECONDITION otherwise); listed oldest first (NOT_FOUND for an unknown decision).
  absl::StatusOr<v1::Counterfactual> PutCounterfactual(const v1::Counterfactual& counterfactual);
  absl::StatusOr<std::vector<v1::Counterfactual>> ListCounterfactuals(const std::string& decision_id);
  // Stores an operator override on an existing decision (UUID assigned when empty).
  absl::StatusOr<v1::Override> PutOverride(const v1::Override& override_in);
  // Oldest first; NOT_FOUND for an unknown decision.
  absl::StatusOr<std::vector<v1::Override>> ListOverrides(const std::string& decision_id);

  // --- Commands (commands.cc).
  // Inserts a command (or updates the row of the same command_id). command_id, skill and a
  // state are required; a non-empty decision_id must name a stored decision
  // (FAILED_PRECONDITION otherwise). An ended command (SUCCEEDED, ABORTED, CANCELED,
  // REJECTED) never changes: another state for it is FAILED_PRECONDITION, the same one a
  // no-op that returns the stored row.
  absl::StatusOr<v1::CommandResult> PutCommand(const v1::CommandResult& command);
  // Commands of an episode (episode_id) or of a decision (decision_id); exactly one of the
  // two, or neither with `unresolved_only` (every command not yet ended). Step, then sequence
  // order; empty when there are none.
  absl::StatusOr<std::vector<v1::CommandResult>> ListCommands(const std::string& episode_id,
                                                              const std::string& decision_id,
                                                              bool unresolved_only = false);

  // --- Episode reports (commands.cc).
  // The final report of a stored episode (FAILED_PRECONDITION for an unknown episode or a
  // report with running set); replaces an earlier report of the episode.
  absl::StatusOr<v1::EpisodeReport> PutEpisodeReport(const v1::EpisodeReport& report);
  // NOT_FOUND when the episode has no stored report.
  absl::StatusOr<v1::EpisodeReport> GetEpisodeReport(const std::string& episode_id);

 private:
  explicit Store(StoreOptions options);
  // Clock (store.cc). Ids come from util::NewUuid (the kernel's CSPRNG).
  absl::Time Now() const;
  int64_t NowNs() const;

  // Helpers that run inside an open transaction (mu_ held), by aggregate.
  // Tasks (store.cc).
  absl::Status EnsureTask(const std::string& task);
  // The task's latest concept set and its library's skills, for the import's reader
  // (episode_import.cc; takes mu_, so not inside a transaction).
  absl::StatusOr<recording::TaskVocabulary> StoredVocabulary(const std::string& task);
  // Concept sets and libraries (concept_sets.cc). A new concept-set version
  // (set.version() >= 1) with its concepts, frozen if set.frozen().
  absl::Status InsertConceptSetRows(const v1::ConceptSet& set);
  absl::Status InsertConcepts(int64_t concept_set_id, const v1::ConceptSet& set);
  absl::StatusOr<v1::ConceptSet> ReadConceptSet(const std::string& task, int version);
  // After validation.
  absl::Status UpsertSkillLibrary(const v1::SkillLibrary& library);
  // Episodes and frames (episodes.cc).
  // Inserts the episode and its steps (ALREADY_EXISTS for a taken id).
  absl::Status InsertEpisodeRows(const v1::Episode& episode);
  absl::StatusOr<v1::Episode> ReadEpisode(const std::string& episode_id);
  // Inserts one frame row (after ValidateFrame); a newly written image file is added to
  // `new_files` so that it is removed unless the caller's transaction commits.
  absl::StatusOr<int64_t> InsertFrame(const v1::Frame& frame, NewFileSet* new_files);
  absl::StatusOr<v1::Frame> ReadFrameRow(const Statement& q, bool with_image);
  // Labels (labels_features.cc): inserts or replaces one validated label.
  absl::Status UpsertLabel(const v1::Label& label, int64_t now_ns);
  // Models (models.cc).
  absl::StatusOr<v1::ModelInfo> ReadModelInfo(const std::string& model_version);
  absl::Status ActivateLocked(const std::string& model_version, const std::string& task);
  // Decisions (decisions.cc).
  absl::StatusOr<v1::Decision> ReadDecision(const std::string& decision_id);
  absl::Status RequireDecision(const std::string& decision_id, const char* field);

  // Group commit (durable_writes.cc): runs `write` with mu_ held, inside a savepoint of one
  // transaction shared with the durable writes queued meanwhile, committed once at
  // synchronous = FULL. Returns after that commit with `write`'s own status (a failed write is
  // rolled back to its savepoint, the others in the batch stay), or the commit's failure.
  // Concurrent decisions and commands share one fsync instead of queueing for one each.
  absl::Status WriteDurably(absl::FunctionRef<absl::Status()> write);
  struct QueuedWrite;
  void CommitBatch(const std::vector<QueuedWrite*>& batch);

  StoreOptions options_;
  std::string frames_dir_;
  absl::Mutex queue_mu_;
  std::vector<QueuedWrite*> queue_;  // guarded by queue_mu_
  bool committing_ = false;           // guarded by queue_mu_: a batch is being written
  absl::Mutex mu_;
  std::unique_ptr<Database> db_;
};

// Validation used by Store and available to callers that want to fail early (the ingest
// service): INVALID_ARGUMENT naming the field. (episodes.cc)
absl::Status ValidateFrame(const v1::Frame& frame);
absl::Status ValidateEpisode(const v1::Episode& episode);

}  // namespace concepttree::store
