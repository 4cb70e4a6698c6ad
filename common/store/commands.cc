// Store: commands (the gateway's record of every skill command; an ended command never
// changes) and final episode reports.
#include <optional>

#include "absl/strings/str_cat.h"
#include "common/store/store.h"
#include "common/store/store_internal.h"
#include "common/util/status_macros.h"

namespace concepttree::store {

using internal::Exists;
using internal::Q;
using internal::SetTime;
using internal::ToNs;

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

absl::Status ValidateCommand(const v1::CommandResult& in) {
  if (in.command_id().empty()) return absl::InvalidArgumentError("command.command_id is empty");
  if (in.skill().empty()) return absl::InvalidArgumentError("command.skill is empty");
  if (in.state() == v1::COMMAND_STATE_UNSPECIFIED || !v1::CommandState_IsValid(in.state()))
    return absl::InvalidArgumentError(absl::StrCat("command ", Q(in.command_id()), ": state is not set"));
  if (!(in.progress() >= 0.0 && in.progress() <= 1.0))
    return absl::InvalidArgumentError(
        absl::StrCat("command ", Q(in.command_id()), ": progress ", in.progress(), " is outside [0, 1]"));
  return absl::OkStatus();
}

// Checks `in` against the stored row of its command_id, if any: skill and decision never
// change, an ended command never changes. Returns the stored row when the write is a no-op
// (the same final state again), nullopt when it should be written.
absl::StatusOr<std::optional<v1::CommandResult>> CheckStoredCommand(Database& db, const v1::CommandResult& in) {
  ASSIGN_OR_RETURN(Statement q,
                   db.Prepare(absl::StrCat("SELECT ", kCommandColumns, " FROM commands WHERE command_id = ?")));
  q.BindText(1, in.command_id());
  ASSIGN_OR_RETURN(bool found, q.Step());
  if (!found) return std::nullopt;
  v1::CommandResult stored = CommandFromRow(q);
  if (stored.decision_id() != in.decision_id() || stored.skill() != in.skill())
    return absl::FailedPreconditionError(
        absl::StrCat("command ", Q(in.command_id()), " is stored with skill ", Q(stored.skill()), " and decision ",
                     Q(stored.decision_id()), "; a command's skill and decision never change"));
  if (!EndedState(stored.state())) return std::nullopt;
  if (stored.state() == in.state()) return stored;
  return absl::FailedPreconditionError(absl::StrCat("command ", Q(in.command_id()), " already ended as ",
                                                    v1::CommandState_Name(stored.state()), "; it cannot become ",
                                                    v1::CommandState_Name(in.state())));
}

absl::Status UpsertCommandRow(Database& db, const v1::CommandResult& in) {
  ASSIGN_OR_RETURN(
      Statement q,
      db.Prepare(absl::StrCat(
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
  return q.Run();
}

}  // namespace

// ---------------------------------------------------------------------------------------
// Commands

absl::StatusOr<v1::CommandResult> Store::PutCommand(const v1::CommandResult& in) {
  RETURN_IF_ERROR(ValidateCommand(in));
  std::optional<v1::CommandResult> unchanged;
  RETURN_IF_ERROR(WriteDurably([&]() -> absl::Status {
    if (!in.decision_id().empty()) RETURN_IF_ERROR(RequireDecision(in.decision_id(), "command.decision_id"));
    ASSIGN_OR_RETURN(unchanged, CheckStoredCommand(*db_, in));
    if (unchanged) return absl::OkStatus();
    return UpsertCommandRow(*db_, in);
  }));
  if (unchanged) return *std::move(unchanged);
  return in;
}

absl::StatusOr<std::vector<v1::CommandResult>> Store::ListCommands(const std::string& episode_id,
                                                                   const std::string& decision_id,
                                                                   bool unresolved_only) {
  if (!episode_id.empty() && !decision_id.empty())
    return absl::InvalidArgumentError("set at most one of episode_id and decision_id");
  if (episode_id.empty() && decision_id.empty() && !unresolved_only)
    return absl::InvalidArgumentError("set episode_id or decision_id (or unresolved_only for every open command)");
  const std::string open_states =
      absl::StrCat("state IN (", v1::COMMAND_STATE_PENDING, ", ", v1::COMMAND_STATE_SENT, ", ",
                   v1::COMMAND_STATE_ACCEPTED, ", ", v1::COMMAND_STATE_EXECUTING, ")");
  std::string where = episode_id.empty() && decision_id.empty() ? "1"
                      : episode_id.empty()                       ? "decision_id = ?"
                                                                 : "episode_id = ?";
  if (unresolved_only) absl::StrAppend(&where, " AND ", open_states);
  absl::MutexLock lock(&mu_);
  ASSIGN_OR_RETURN(Statement q, db_->Prepare(absl::StrCat("SELECT ", kCommandColumns, " FROM commands WHERE ", where,
                                                          " ORDER BY step, sequence, rowid")));
  if (!episode_id.empty() || !decision_id.empty()) q.BindText(1, episode_id.empty() ? decision_id : episode_id);
  std::vector<v1::CommandResult> out;
  while (true) {
    ASSIGN_OR_RETURN(bool row, q.Step());
    if (!row) break;
    out.push_back(CommandFromRow(q));
  }
  return out;
}

// ---------------------------------------------------------------------------------------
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
  Transaction txn(db_.get(), Durability::kPowerLoss);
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
