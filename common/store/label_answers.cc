// Label answers: a VLM's answer about one skill window (or why it has none), stored with the
// labels of the window's frames in one transaction — the first frame labelled, the others
// copied from it (paper App. A.3) — and found again by its cache key.
#include <cmath>

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "common/store/store.h"
#include "common/store/store_internal.h"
#include "common/util/status_macros.h"
#include "common/util/uuid.h"

namespace concepttree::store {

using internal::Exists;
using internal::ParseBlob;
using internal::Q;
using internal::SetTime;
using internal::ToNs;

namespace {

constexpr size_t kMaxRawReplyBytes = 64 * 1024;

absl::Status ValidateLabelAnswer(const v1::LabelAnswer& a) {
  const auto bad = [](const std::string& m) { return absl::InvalidArgumentError(absl::StrCat("label_answer.", m)); };
  if (a.episode_id().empty()) return bad("episode_id is empty");
  if (a.step() < 0) return bad(absl::StrCat("step must be >= 0, got ", a.step()));
  if (a.frame_id() <= 0) return bad(absl::StrCat("frame_id must be > 0, got ", a.frame_id()));
  if (a.annotator().empty()) return bad("annotator is empty");
  if (a.image_sha256().size() != 64) return bad("image_sha256 must be 64 hex digits");
  if (a.concept_set_version() <= 0) return bad(absl::StrCat("concept_set_version must be >= 1, got ", a.concept_set_version()));
  if (a.model().empty()) return bad("model is empty");
  if (a.prompt_version().empty()) return bad("prompt_version is empty");
  if (a.ok() && !a.failure().empty()) return bad("failure is set on a valid answer");
  if (!a.ok() && a.failure().empty()) return bad("failure is empty: a failed answer names its reason");
  if (!a.ok() && a.values_size() > 0) return bad("values are set on a failed answer");
  for (int i = 0; i < a.values_size(); ++i)
    if (a.values(i) != 0 && a.values(i) != 1) return bad(absl::StrCat("values[", i, "] must be 0 or 1, got ", a.values(i)));
  if (a.raw_reply().size() > kMaxRawReplyBytes)
    return bad(absl::StrCat("raw_reply is ", a.raw_reply().size(), " bytes; at most ", kMaxRawReplyBytes));
  if (a.prompt_tokens() < 0 || a.completion_tokens() < 0 || a.requests() < 0 || !std::isfinite(a.latency_ms()) ||
      a.latency_ms() < 0)
    return bad("tokens, requests and latency_ms must be finite and >= 0");
  return absl::OkStatus();
}

}  // namespace

// Long by design: the checks of one stored answer against its episode, concept set and window
// all run inside the transaction that writes it.
absl::StatusOr<v1::LabelAnswer> Store::PutLabelAnswer(const v1::LabelAnswer& in) {
  RETURN_IF_ERROR(ValidateLabelAnswer(in));
  absl::MutexLock lock(&mu_);
  v1::LabelAnswer a = in;
  if (a.answer_id().empty()) a.set_answer_id(util::NewUuid());
  if (!a.has_time()) SetTime(NowNs(), a.mutable_time());
  Transaction txn(db_.get());
  RETURN_IF_ERROR(txn.Begin());
  ASSIGN_OR_RETURN(Statement ep, db_->Prepare("SELECT task FROM episodes WHERE episode_id = ?"));
  ep.BindText(1, a.episode_id());
  ASSIGN_OR_RETURN(bool has_episode, ep.Step());
  if (!has_episode)
    return absl::FailedPreconditionError(absl::StrCat("label_answer.episode_id: episode ", Q(a.episode_id()), " does not exist"));
  const std::string task = ep.ColumnText(0);
  absl::StatusOr<v1::ConceptSet> set = ReadConceptSet(task, a.concept_set_version());
  if (!set.ok()) return absl::FailedPreconditionError(absl::StrCat("label_answer.concept_set_version: ", set.status().message()));
  if (a.ok() && a.values_size() != set->concepts_size())
    return absl::InvalidArgumentError(absl::StrCat("label_answer.values has ", a.values_size(), " values; concept set ",
                                                   Q(task), " version ", set->version(), " has ", set->concepts_size()));
  // The window's frames; the answer is about its first.
  ASSIGN_OR_RETURN(Statement fq, db_->Prepare("SELECT frame_id, window_index FROM frames WHERE episode_id = ? AND step = ? "
                                              "ORDER BY window_index, frame_id"));
  fq.BindText(1, a.episode_id());
  fq.BindInt(2, a.step());
  std::vector<std::pair<int64_t, int>> frames;
  while (true) {
    ASSIGN_OR_RETURN(bool row, fq.Step());
    if (!row) break;
    frames.emplace_back(fq.ColumnInt64(0), fq.ColumnInt(1));
  }
  if (frames.empty())
    return absl::FailedPreconditionError(
        absl::StrCat("label_answer: episode ", Q(a.episode_id()), " has no frames in window ", a.step()));
  bool first = false;
  for (const auto& [id, index] : frames) first |= id == a.frame_id() && index == 0;
  if (!first)
    return absl::InvalidArgumentError(absl::StrCat("label_answer.frame_id: frame ", a.frame_id(),
                                                   " is not the first frame of window ", a.step(), " of episode ",
                                                   Q(a.episode_id())));
  if (a.ok()) {
    ASSIGN_OR_RETURN(Statement dup, db_->Prepare("SELECT 1 FROM label_answers WHERE episode_id = ? AND step = ? AND "
                                                 "annotator = ? AND concept_set_version = ? AND ok = 1"));
    dup.BindText(1, a.episode_id());
    dup.BindInt(2, a.step());
    dup.BindText(3, a.annotator());
    dup.BindInt(4, a.concept_set_version());
    ASSIGN_OR_RETURN(bool exists, dup.Step());
    if (exists)
      return absl::AlreadyExistsError(absl::StrCat("window ", a.step(), " of episode ", Q(a.episode_id()),
                                                   " already has an answer from annotator ", Q(a.annotator())));
  }
  ASSIGN_OR_RETURN(Statement ins, db_->Prepare("INSERT INTO label_answers (answer_id, episode_id, step, frame_id, annotator, "
                                               "task, image_sha256, concept_set_version, model, prompt_version, ok, "
                                               "record, time_ns) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)"));
  ins.BindText(1, a.answer_id());
  ins.BindText(2, a.episode_id());
  ins.BindInt(3, a.step());
  ins.BindInt64(4, a.frame_id());
  ins.BindText(5, a.annotator());
  ins.BindText(6, task);
  ins.BindText(7, a.image_sha256());
  ins.BindInt(8, a.concept_set_version());
  ins.BindText(9, a.model());
  ins.BindText(10, a.prompt_version());
  ins.BindBool(11, a.ok());
  ins.BindBlob(12, a.SerializeAsString());
  ins.BindInt64(13, ToNs(a.time()));
  absl::Status inserted = ins.Run();
  if (!inserted.ok() && absl::StrContains(inserted.message(), "UNIQUE"))
    return absl::AlreadyExistsError(absl::StrCat("label answer ", Q(a.answer_id()), " already exists"));
  RETURN_IF_ERROR(inserted);
  if (a.ok()) {
    const int64_t now = NowNs();
    for (const auto& [frame_id, index] : frames)
      for (int c = 0; c < set->concepts_size(); ++c) {
        v1::Label l;
        l.set_frame_id(frame_id);
        l.set_concept_name(set->concepts(c).name());
        l.set_value(a.values(c));
        l.set_annotator(a.annotator());
        l.set_model(a.model());
        l.set_prompt_version(a.prompt_version());
        l.set_copied_from_window_start(index != 0);
        if (index == 0) l.set_raw_reply(a.raw_reply());
        RETURN_IF_ERROR(UpsertLabel(l, now));
      }
  }
  RETURN_IF_ERROR(txn.Commit());
  return a;
}

absl::StatusOr<std::optional<v1::LabelAnswer>> Store::FindLabelAnswer(const LabelAnswerKey& key) {
  if (key.task.empty() || key.image_sha256.empty() || key.model.empty() || key.prompt_version.empty() ||
      key.concept_set_version <= 0)
    return absl::InvalidArgumentError(
        "find_label_answer needs task, image_sha256, concept_set_version (>= 1), model and prompt_version");
  absl::MutexLock lock(&mu_);
  ASSIGN_OR_RETURN(Statement q, db_->Prepare("SELECT answer_id, record FROM label_answers WHERE task = ? AND "
                                             "image_sha256 = ? AND concept_set_version = ? AND model = ? AND "
                                             "prompt_version = ? AND ok = 1 ORDER BY time_ns, rowid LIMIT 1"));
  q.BindText(1, key.task);
  q.BindText(2, key.image_sha256);
  q.BindInt(3, key.concept_set_version);
  q.BindText(4, key.model);
  q.BindText(5, key.prompt_version);
  ASSIGN_OR_RETURN(bool row, q.Step());
  if (!row) return std::nullopt;
  v1::LabelAnswer a;
  RETURN_IF_ERROR(ParseBlob(q.ColumnBlob(1), &a, absl::StrCat("label answer ", Q(q.ColumnText(0)))));
  return a;
}

absl::StatusOr<std::vector<v1::LabelAnswer>> Store::ListLabelAnswers(const std::string& episode_id,
                                                                     const std::string& annotator) {
  if (episode_id.empty()) return absl::InvalidArgumentError("list_label_answers.episode_id is empty");
  absl::MutexLock lock(&mu_);
  ASSIGN_OR_RETURN(bool exists, Exists(*db_, "SELECT 1 FROM episodes WHERE episode_id = ?", episode_id));
  if (!exists) return absl::NotFoundError(absl::StrCat("episode ", Q(episode_id), " not found"));
  ASSIGN_OR_RETURN(Statement q,
                   db_->Prepare(absl::StrCat("SELECT answer_id, record FROM label_answers WHERE episode_id = ?1",
                                             annotator.empty() ? "" : " AND annotator = ?2", " ORDER BY time_ns, rowid")));
  q.BindText(1, episode_id);
  if (!annotator.empty()) q.BindText(2, annotator);
  std::vector<v1::LabelAnswer> out;
  while (true) {
    ASSIGN_OR_RETURN(bool row, q.Step());
    if (!row) break;
    RETURN_IF_ERROR(ParseBlob(q.ColumnBlob(1), &out.emplace_back(), absl::StrCat("label answer ", Q(q.ColumnText(0)))));
  }
  return out;
}

}  // namespace concepttree::store
