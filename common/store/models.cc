// Store: models (validated model files, info derived from them, immutable versions) and
// their activation (exactly one active model per task once any was activated).
#include <cmath>
#include <utility>

#include "absl/strings/str_cat.h"
#include "common/model/model_file.h"
#include "common/store/store.h"
#include "common/store/store_internal.h"
#include "common/util/status_macros.h"

namespace concepttree::store {

using internal::Exists;
using internal::Q;
using internal::SetTime;
using internal::ToNs;

namespace {

// Validates the model file and returns `info_in` completed from it: task, version, history,
// encoder, sizes and metrics where unset; `active` false. `created` is left to the caller.
absl::StatusOr<v1::ModelInfo> CompleteModelInfo(const v1::ModelInfo& info_in, const v1::ModelFile& model) {
  if (absl::Status s = model::ValidateModelFile(model); !s.ok())
    return absl::InvalidArgumentError(absl::StrCat("model: ", s.message()));
  v1::ModelInfo info = info_in;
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
  info.set_active(false);
  return info;
}

// An empty model_version becomes the task's next free "<task>-<n>"; a given one must be
// new (ALREADY_EXISTS: versions are immutable).
absl::Status AssignModelVersion(Database& db, v1::ModelInfo* info) {
  if (!info->model_version().empty()) {
    ASSIGN_OR_RETURN(bool taken, Exists(db, "SELECT 1 FROM models WHERE model_version = ?", info->model_version()));
    if (taken)
      return absl::AlreadyExistsError(absl::StrCat("model version ", Q(info->model_version()),
                                                   " already exists; versions are immutable (leave it empty to get "
                                                   "the next one)"));
    return absl::OkStatus();
  }
  ASSIGN_OR_RETURN(Statement c, db.Prepare("SELECT count(*) FROM models WHERE task = ?"));
  c.BindText(1, info->task());
  RETURN_IF_ERROR(c.Step().status());
  for (int64_t n = c.ColumnInt64(0) + 1;; ++n) {
    const std::string candidate = absl::StrCat(info->task(), "-", n);
    ASSIGN_OR_RETURN(bool taken, Exists(db, "SELECT 1 FROM models WHERE model_version = ?", candidate));
    if (!taken) {
      info->set_model_version(candidate);
      return absl::OkStatus();
    }
  }
}

// The models row (inactive) and its metrics.
absl::Status InsertModelRows(Database& db, const v1::ModelInfo& info, const v1::ModelFile& model) {
  {
    ASSIGN_OR_RETURN(Statement q,
                     db.Prepare("INSERT INTO models (model_version, task, created_ns, active, history, encoder_id, "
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
    ASSIGN_OR_RETURN(Statement q, db.Prepare("INSERT INTO model_metrics (model_version, name, value) VALUES (?, ?, ?)"));
    q.BindText(1, info.model_version());
    q.BindText(2, name);
    q.BindDouble(3, value);
    RETURN_IF_ERROR(q.Run());
  }
  return absl::OkStatus();
}

}  // namespace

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
  ASSIGN_OR_RETURN(v1::ModelInfo info, CompleteModelInfo(info_in, model_in));
  if (!info.has_created()) SetTime(NowNs(), info.mutable_created());

  absl::MutexLock lock(&mu_);
  Transaction txn(db_.get());
  RETURN_IF_ERROR(txn.Begin());
  RETURN_IF_ERROR(EnsureTask(info.task()));
  RETURN_IF_ERROR(AssignModelVersion(*db_, &info));
  v1::ModelFile model = model_in;
  model.set_model_version(info.model_version());
  RETURN_IF_ERROR(InsertModelRows(*db_, info, model));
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
    ASSIGN_OR_RETURN(versions, internal::FirstColumnTexts(q));
  }
  return internal::ReadEach(versions, [this](const std::string& v) { return ReadModelInfo(v); });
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

}  // namespace concepttree::store
