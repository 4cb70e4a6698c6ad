#include "common/store/store_internal.h"

#include "absl/strings/str_cat.h"
#include "common/model/path_confidence.h"
#include "common/util/status_macros.h"

namespace concepttree::store::internal {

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

std::string Q(const std::string& s) { return absl::StrCat("'", s, "'"); }

absl::Status Prefix(const absl::Status& s, const std::string& what) {
  if (s.ok()) return s;
  return absl::Status(s.code(), absl::StrCat(what, ": ", s.message()));
}

absl::StatusOr<bool> Exists(Database& db, const std::string& sql, const std::string& key) {
  ASSIGN_OR_RETURN(Statement q, db.Prepare(sql));
  q.BindText(1, key);
  return q.Step();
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

// ---------------------------------------------------------------------------------------
// Decision rows

const char kDecisionColumns[] =
    "d.decision_id, d.model_version, coalesce(d.episode_id, ''), d.robot_id, coalesce(d.frame_id, 0), d.step, "
    "d.concepts, d.previous_concepts, d.path, d.skill, d.min_margin, d.time_ns, d.expected_skill, "
    "EXISTS (SELECT 1 FROM interventions i WHERE i.decision_id = d.decision_id), d.camera_id, d.frame_sequence";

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
  d.set_path_confidence(model::PathConfidence(d.path()));
  SetTime(q.ColumnInt64(11), d.mutable_time());
  d.set_expected_skill(q.ColumnText(12));
  d.set_intervened(q.ColumnBool(13));
  d.set_camera_id(q.ColumnText(14));
  if (const int64_t seq = q.ColumnInt64(15); seq >= 0) d.set_frame_sequence(seq);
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

absl::StatusOr<std::vector<std::string>> FirstColumnTexts(Statement& q) {
  std::vector<std::string> out;
  while (true) {
    ASSIGN_OR_RETURN(bool row, q.Step());
    if (!row) return out;
    out.push_back(q.ColumnText(0));
  }
}

}  // namespace concepttree::store::internal
