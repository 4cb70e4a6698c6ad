// Store: decisions (immutable; path and leaf distribution also as rows), interventions and
// operator overrides on them. Audit, the decision query, is in audit.cc.
#include <cmath>

#include "absl/strings/str_cat.h"
#include "common/store/store.h"
#include "common/store/store_internal.h"
#include "common/util/status_macros.h"
#include "common/util/uuid.h"

namespace concepttree::store {

using internal::DecisionFromRow;
using internal::Exists;
using internal::ExistsId;
using internal::FillLeafDistribution;
using internal::kDecisionColumns;
using internal::ParseBlob;
using internal::Q;
using internal::SetTime;
using internal::ToNs;

namespace {

std::string ValidatePathSteps(const v1::DecisionPath& path, const std::string& field) {
  for (int i = 0; i < path.steps_size(); ++i) {
    if (path.steps(i).concept_name().empty()) return absl::StrCat(field, ".steps[", i, "].concept_name is empty");
  }
  return "";
}

absl::Status ValidateDecision(const v1::Decision& in) {
  if (in.model_version().empty()) return absl::InvalidArgumentError("decision.model_version is empty");
  if (in.skill().empty()) return absl::InvalidArgumentError("decision.skill is empty");
  if (in.frame_id() < 0)
    return absl::InvalidArgumentError(absl::StrCat("decision.frame_id must be >= 0 (0 = none), got ", in.frame_id()));
  if (std::string e = ValidatePathSteps(in.path(), "decision.path"); !e.empty()) return absl::InvalidArgumentError(e);
  for (int i = 0; i < in.leaf_distribution_size(); ++i)
    if (in.leaf_distribution(i).skill().empty())
      return absl::InvalidArgumentError(absl::StrCat("decision.leaf_distribution[", i, "].skill is empty"));
  return absl::OkStatus();
}

// A new id, a registered model and (when set) a stored frame.
absl::Status CheckDecisionRefs(Database& db, const v1::Decision& d) {
  ASSIGN_OR_RETURN(bool dup, Exists(db, "SELECT 1 FROM decisions WHERE decision_id = ?", d.decision_id()));
  if (dup)
    return absl::AlreadyExistsError(
        absl::StrCat("decision ", Q(d.decision_id()), " already exists; decisions are immutable"));
  ASSIGN_OR_RETURN(bool model, Exists(db, "SELECT 1 FROM models WHERE model_version = ?", d.model_version()));
  if (!model)
    return absl::FailedPreconditionError(absl::StrCat("decision.model_version: model ", Q(d.model_version()),
                                                      " is not registered in the store (PutModel first)"));
  if (d.frame_id() != 0) {
    ASSIGN_OR_RETURN(bool fr, ExistsId(db, "SELECT 1 FROM frames WHERE frame_id = ?", d.frame_id()));
    if (!fr)
      return absl::FailedPreconditionError(absl::StrCat("decision.frame_id: frame ", d.frame_id(), " does not exist"));
  }
  return absl::OkStatus();
}

// The stored frame a decision names by its stream coordinates (0: not stored yet).
absl::StatusOr<int64_t> FrameByStreamPosition(Database& db, const v1::Decision& d) {
  if (!d.has_frame_sequence() || d.episode_id().empty()) return 0;
  ASSIGN_OR_RETURN(Statement q, db.Prepare("SELECT frame_id FROM frames WHERE episode_id = ? AND sequence = ? AND "
                                           "robot_id = ? AND camera_id = ? ORDER BY frame_id DESC LIMIT 1"));
  q.BindText(1, d.episode_id());
  q.BindInt64(2, d.frame_sequence());
  q.BindText(3, d.robot_id());
  q.BindText(4, d.camera_id());
  ASSIGN_OR_RETURN(bool row, q.Step());
  return row ? q.ColumnInt64(0) : 0;
}

absl::Status InsertDecisionRow(Database& db, const v1::Decision& d) {
  int64_t frame_id = d.frame_id();
  if (frame_id == 0) {
    ASSIGN_OR_RETURN(frame_id, FrameByStreamPosition(db, d));
  }
  ASSIGN_OR_RETURN(Statement q,
                   db.Prepare("INSERT INTO decisions (decision_id, model_version, episode_id, robot_id, frame_id, "
                              "step, concepts, previous_concepts, path, skill, min_margin, time_ns, "
                              "expected_skill, camera_id, frame_sequence) "
                              "VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)"));
  q.BindText(1, d.decision_id());
  q.BindText(2, d.model_version());
  q.BindTextOrNull(3, d.episode_id());
  q.BindText(4, d.robot_id());
  if (frame_id == 0) {
    q.BindNull(5);
  } else {
    q.BindInt64(5, frame_id);
  }
  q.BindText(14, d.camera_id());
  q.BindInt64(15, d.has_frame_sequence() ? d.frame_sequence() : -1);
  q.BindInt(6, d.step());
  q.BindBlob(7, d.concepts().SerializeAsString());
  q.BindBlob(8, d.previous_concepts().SerializeAsString());
  q.BindBlob(9, d.path().SerializeAsString());
  q.BindText(10, d.skill());
  q.BindDouble(11, d.min_margin());
  q.BindInt64(12, ToNs(d.time()));
  q.BindText(13, d.expected_skill());
  return q.Run();
}

// The path as rows (for "concept on path" audits) and the leaf distribution.
absl::Status InsertDecisionChildRows(Database& db, const v1::Decision& d) {
  for (int i = 0; i < d.path().steps_size(); ++i) {
    const v1::PathStep& s = d.path().steps(i);
    ASSIGN_OR_RETURN(Statement q,
                     db.Prepare("INSERT INTO decision_path_concepts (decision_id, position, node, feature, "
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
    ASSIGN_OR_RETURN(Statement q, db.Prepare("INSERT INTO decision_leaf_distribution (decision_id, position, skill, "
                                             "probability) VALUES (?, ?, ?, ?)"));
    q.BindText(1, d.decision_id());
    q.BindInt(2, i);
    q.BindText(3, d.leaf_distribution(i).skill());
    q.BindDouble(4, d.leaf_distribution(i).probability());
    RETURN_IF_ERROR(q.Run());
  }
  return absl::OkStatus();
}

absl::Status ValidateIntervention(const v1::Intervention& in) {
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
  return absl::OkStatus();
}

absl::Status InsertInterventionRows(Database& db, const v1::Intervention& iv) {
  {
    ASSIGN_OR_RETURN(Statement q, db.Prepare("INSERT INTO interventions (intervention_id, decision_id, new_path, "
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
    ASSIGN_OR_RETURN(Statement q, db.Prepare("INSERT INTO intervention_edits (intervention_id, position, "
                                             "concept_name, copy, value) VALUES (?, ?, ?, ?, ?)"));
    q.BindText(1, iv.intervention_id());
    q.BindInt(2, i);
    q.BindText(3, iv.edits(i).concept_name());
    q.BindInt(4, iv.edits(i).copy());
    q.BindDouble(5, iv.edits(i).value());
    RETURN_IF_ERROR(q.Run());
  }
  return absl::OkStatus();
}

absl::Status ReadInterventionEdits(Database& db, v1::Intervention* iv) {
  ASSIGN_OR_RETURN(Statement q, db.Prepare("SELECT concept_name, copy, value FROM intervention_edits "
                                           "WHERE intervention_id = ? ORDER BY position"));
  q.BindText(1, iv->intervention_id());
  while (true) {
    ASSIGN_OR_RETURN(bool row, q.Step());
    if (!row) break;
    auto* e = iv->add_edits();
    e->set_concept_name(q.ColumnText(0));
    e->set_copy(static_cast<v1::ConceptCopy>(q.ColumnInt(1)));
    e->set_value(q.ColumnDouble(2));
  }
  return absl::OkStatus();
}

absl::Status ValidateCounterfactual(const v1::Counterfactual& in) {
  if (in.decision_id().empty()) return absl::InvalidArgumentError("counterfactual.decision_id is empty");
  if (in.skill().empty()) return absl::InvalidArgumentError("counterfactual.skill is empty");
  for (int i = 0; i < in.edits_size(); ++i) {
    const v1::ConceptEdit& e = in.edits(i);
    if (e.concept_name().empty())
      return absl::InvalidArgumentError(absl::StrCat("counterfactual.edits[", i, "].concept_name is empty"));
    if (!std::isfinite(e.value()) || (e.has_before() && !std::isfinite(e.before())))
      return absl::InvalidArgumentError(absl::StrCat("counterfactual.edits[", i, "]: a value is not finite"));
  }
  if (!std::isfinite(in.total_change()) || in.total_change() < 0)
    return absl::InvalidArgumentError("counterfactual.total_change must be a finite number >= 0");
  if (std::string e = ValidatePathSteps(in.path(), "counterfactual.path"); !e.empty()) return absl::InvalidArgumentError(e);
  return absl::OkStatus();
}

// NOT_FOUND for an unknown decision (the List* reads).
absl::Status FindDecision(Database& db, const std::string& decision_id) {
  ASSIGN_OR_RETURN(bool exists, Exists(db, "SELECT 1 FROM decisions WHERE decision_id = ?", decision_id));
  if (!exists) return absl::NotFoundError(absl::StrCat("decision ", Q(decision_id), " not found"));
  return absl::OkStatus();
}

}  // namespace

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
  RETURN_IF_ERROR(ValidateDecision(in));
  v1::Decision d = in;
  if (d.decision_id().empty()) d.set_decision_id(util::NewUuid());
  if (!d.has_time()) SetTime(NowNs(), d.mutable_time());
  d.set_intervened(false);
  RETURN_IF_ERROR(WriteDurably([&]() -> absl::Status {
    RETURN_IF_ERROR(CheckDecisionRefs(*db_, d));
    RETURN_IF_ERROR(InsertDecisionRow(*db_, d));
    return InsertDecisionChildRows(*db_, d);
  }));
  return d;
}

absl::StatusOr<v1::Decision> Store::GetDecision(const std::string& id) {
  if (id.empty()) return absl::InvalidArgumentError("decision_id is empty");
  absl::MutexLock lock(&mu_);
  return ReadDecision(id);
}

// ---------------------------------------------------------------------------------------
// Interventions

absl::StatusOr<v1::Intervention> Store::PutIntervention(const v1::Intervention& in) {
  RETURN_IF_ERROR(ValidateIntervention(in));
  absl::MutexLock lock(&mu_);
  v1::Intervention iv = in;
  if (iv.intervention_id().empty()) iv.set_intervention_id(util::NewUuid());
  if (!iv.has_time()) SetTime(NowNs(), iv.mutable_time());
  for (v1::ConceptEdit& e : *iv.mutable_edits())
    if (e.copy() == v1::CONCEPT_COPY_UNSPECIFIED) e.set_copy(v1::CONCEPT_COPY_CURRENT);

  Transaction txn(db_.get(), Durability::kPowerLoss);
  RETURN_IF_ERROR(txn.Begin());
  RETURN_IF_ERROR(RequireDecision(iv.decision_id(), "intervention.decision_id"));
  {
    ASSIGN_OR_RETURN(bool dup,
                     Exists(*db_, "SELECT 1 FROM interventions WHERE intervention_id = ?", iv.intervention_id()));
    if (dup) return absl::AlreadyExistsError(absl::StrCat("intervention ", Q(iv.intervention_id()), " already exists"));
  }
  RETURN_IF_ERROR(InsertInterventionRows(*db_, iv));
  RETURN_IF_ERROR(txn.Commit());
  return iv;
}

absl::StatusOr<std::vector<v1::Intervention>> Store::ListInterventions(const std::string& decision_id) {
  if (decision_id.empty()) return absl::InvalidArgumentError("decision_id is empty");
  absl::MutexLock lock(&mu_);
  RETURN_IF_ERROR(FindDecision(*db_, decision_id));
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
  for (v1::Intervention& iv : out) RETURN_IF_ERROR(ReadInterventionEdits(*db_, &iv));
  return out;
}

// ---------------------------------------------------------------------------------------
// Counterfactuals: the record is stored whole (it is read back whole, by decision).

absl::StatusOr<v1::Counterfactual> Store::PutCounterfactual(const v1::Counterfactual& in) {
  RETURN_IF_ERROR(ValidateCounterfactual(in));
  absl::MutexLock lock(&mu_);
  v1::Counterfactual cf = in;
  if (cf.counterfactual_id().empty()) cf.set_counterfactual_id(util::NewUuid());
  if (!cf.has_time()) SetTime(NowNs(), cf.mutable_time());
  for (v1::ConceptEdit& e : *cf.mutable_edits())
    if (e.copy() == v1::CONCEPT_COPY_UNSPECIFIED) e.set_copy(v1::CONCEPT_COPY_CURRENT);
  Transaction txn(db_.get(), Durability::kPowerLoss);
  RETURN_IF_ERROR(txn.Begin());
  RETURN_IF_ERROR(RequireDecision(cf.decision_id(), "counterfactual.decision_id"));
  ASSIGN_OR_RETURN(bool dup, Exists(*db_, "SELECT 1 FROM counterfactuals WHERE counterfactual_id = ?",
                                    cf.counterfactual_id()));
  if (dup) return absl::AlreadyExistsError(absl::StrCat("counterfactual ", Q(cf.counterfactual_id()), " already exists"));
  ASSIGN_OR_RETURN(Statement q, db_->Prepare("INSERT INTO counterfactuals (counterfactual_id, decision_id, skill, "
                                             "record, time_ns) VALUES (?, ?, ?, ?, ?)"));
  q.BindText(1, cf.counterfactual_id());
  q.BindText(2, cf.decision_id());
  q.BindText(3, cf.skill());
  q.BindBlob(4, cf.SerializeAsString());
  q.BindInt64(5, ToNs(cf.time()));
  RETURN_IF_ERROR(q.Run());
  RETURN_IF_ERROR(txn.Commit());
  return cf;
}

absl::StatusOr<std::vector<v1::Counterfactual>> Store::ListCounterfactuals(const std::string& decision_id) {
  if (decision_id.empty()) return absl::InvalidArgumentError("decision_id is empty");
  absl::MutexLock lock(&mu_);
  RETURN_IF_ERROR(FindDecision(*db_, decision_id));
  ASSIGN_OR_RETURN(Statement q, db_->Prepare("SELECT counterfactual_id, record FROM counterfactuals "
                                             "WHERE decision_id = ? ORDER BY time_ns, rowid"));
  q.BindText(1, decision_id);
  std::vector<v1::Counterfactual> out;
  while (true) {
    ASSIGN_OR_RETURN(bool row, q.Step());
    if (!row) break;
    RETURN_IF_ERROR(ParseBlob(q.ColumnBlob(1), &out.emplace_back(), absl::StrCat("counterfactual ", Q(q.ColumnText(0)))));
  }
  return out;
}

// ---------------------------------------------------------------------------------------
// Operator overrides

absl::StatusOr<v1::Override> Store::PutOverride(const v1::Override& in) {
  if (in.decision_id().empty()) return absl::InvalidArgumentError("override.decision_id is empty");
  if (in.skill().empty()) return absl::InvalidArgumentError("override.skill is empty");
  absl::MutexLock lock(&mu_);
  v1::Override ov = in;
  if (ov.override_id().empty()) ov.set_override_id(util::NewUuid());
  if (!ov.has_time()) SetTime(NowNs(), ov.mutable_time());
  Transaction txn(db_.get(), Durability::kPowerLoss);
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
  RETURN_IF_ERROR(FindDecision(*db_, decision_id));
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

}  // namespace concepttree::store
