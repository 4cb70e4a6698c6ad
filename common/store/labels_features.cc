// Store: VLM labels (keyed by frame, concept, annotator, model, prompt version) and the
// feature cache (frame × encoder id × encoder version → float32 vector),
// ValidateFeatureKey / ValidateFeatureVectors.
#include <bit>
#include <cmath>
#include <cstring>
#include <set>
#include <string_view>

#include "absl/strings/str_cat.h"
#include "common/store/store.h"
#include "common/store/store_internal.h"
#include "common/util/status_macros.h"

namespace concepttree::store {

static_assert(std::endian::native == std::endian::little,
              "the feature cache stores float32 vectors in host order; it assumes a little-endian host");

using internal::Exists;
using internal::ExistsId;
using internal::Q;

namespace {

absl::Status ValidateLabel(const v1::Label& l, size_t i) {
  const std::string f = absl::StrCat("labels[", i, "]");
  if (l.frame_id() <= 0) return absl::InvalidArgumentError(absl::StrCat(f, ".frame_id must be > 0, got ", l.frame_id()));
  if (l.concept_name().empty()) return absl::InvalidArgumentError(absl::StrCat(f, ".concept_name is empty"));
  if (l.value() != 0 && l.value() != 1)
    return absl::InvalidArgumentError(absl::StrCat(f, ".value must be 0 or 1, got ", l.value()));
  if (l.annotator().empty()) return absl::InvalidArgumentError(absl::StrCat(f, ".annotator is empty"));
  return absl::OkStatus();
}

// INVALID_ARGUMENT when vectors of this encoder version are already stored with another
// dimension.
absl::Status CheckStoredDimension(Database& db, const FeatureKey& encoder, size_t dim) {
  ASSIGN_OR_RETURN(Statement q, db.Prepare("SELECT dim FROM features WHERE encoder_id = ? AND encoder_version = ? "
                                           "LIMIT 1"));
  q.BindText(1, encoder.encoder_id);
  q.BindText(2, encoder.encoder_version);
  ASSIGN_OR_RETURN(bool row, q.Step());
  if (row && static_cast<size_t>(q.ColumnInt64(0)) != dim)
    return absl::InvalidArgumentError(absl::StrCat(
        "features of encoder ", Q(encoder.encoder_id), " version ", Q(encoder.encoder_version),
        " already stored have dimension ", q.ColumnInt(0), ", these have ", dim,
        "; a changed encoder needs a new encoder_version"));
  return absl::OkStatus();
}

// Inserts or replaces the vector of element `i` (FAILED_PRECONDITION for a missing frame).
absl::Status UpsertFeatureVector(Database& db, const FeatureKey& encoder, const FrameFeatureVector& f, size_t i,
                                 int64_t now_ns) {
  ASSIGN_OR_RETURN(bool exists, ExistsId(db, "SELECT 1 FROM frames WHERE frame_id = ?", f.frame_id));
  if (!exists)
    return absl::FailedPreconditionError(
        absl::StrCat("features[", i, "].frame_id: frame ", f.frame_id, " does not exist"));
  ASSIGN_OR_RETURN(Statement q,
                   db.Prepare("INSERT INTO features (frame_id, encoder_id, encoder_version, dim, vector, "
                              "created_ns) VALUES (?, ?, ?, ?, ?, ?) ON CONFLICT (frame_id, encoder_id, "
                              "encoder_version) DO UPDATE SET dim = excluded.dim, vector = excluded.vector, "
                              "created_ns = excluded.created_ns"));
  q.BindInt64(1, f.frame_id);
  q.BindText(2, encoder.encoder_id);
  q.BindText(3, encoder.encoder_version);
  q.BindInt64(4, static_cast<int64_t>(f.values.size()));
  q.BindBlob(5, std::string_view(reinterpret_cast<const char*>(f.values.data()), sizeof(float) * f.values.size()));
  q.BindInt64(6, now_ns);
  return q.Run();
}

}  // namespace

// ---------------------------------------------------------------------------------------
// Validation of the library types

absl::Status ValidateFeatureKey(const FeatureKey& key, const char* call) {
  if (key.encoder_id.empty()) return absl::InvalidArgumentError(absl::StrCat(call, ".encoder_id is empty"));
  if (key.encoder_version.empty()) return absl::InvalidArgumentError(absl::StrCat(call, ".encoder_version is empty"));
  return absl::OkStatus();
}

absl::Status ValidateFeatureVectors(const std::vector<FrameFeatureVector>& features) {
  size_t dim = 0;
  for (size_t i = 0; i < features.size(); ++i) {
    const FrameFeatureVector& f = features[i];
    if (f.frame_id <= 0)
      return absl::InvalidArgumentError(absl::StrCat("features[", i, "].frame_id must be > 0, got ", f.frame_id));
    if (f.values.empty()) return absl::InvalidArgumentError(absl::StrCat("features[", i, "].values is empty"));
    for (float v : f.values)
      if (!std::isfinite(v))
        return absl::InvalidArgumentError(absl::StrCat("features[", i, "].values holds a non-finite value"));
    if (dim == 0) dim = f.values.size();
    if (f.values.size() != dim)
      return absl::InvalidArgumentError(absl::StrCat("features[", i, "] has ", f.values.size(),
                                                     " values but features[0] has ", dim,
                                                     "; one encoder version has one dimension"));
  }
  return absl::OkStatus();
}

// ---------------------------------------------------------------------------------------
// Labels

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

absl::StatusOr<int> Store::PutLabels(const std::vector<v1::Label>& labels) {
  for (size_t i = 0; i < labels.size(); ++i) RETURN_IF_ERROR(ValidateLabel(labels[i], i));
  absl::MutexLock lock(&mu_);
  Transaction txn(db_.get());
  RETURN_IF_ERROR(txn.Begin());
  std::set<int64_t> known_frames;
  const int64_t now = NowNs();
  for (size_t i = 0; i < labels.size(); ++i) {
    const v1::Label& l = labels[i];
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
  return static_cast<int>(labels.size());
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

absl::StatusOr<int> Store::PutFeatures(const FeatureKey& encoder, const std::vector<FrameFeatureVector>& features) {
  RETURN_IF_ERROR(ValidateFeatureKey(encoder, "put_features"));
  RETURN_IF_ERROR(ValidateFeatureVectors(features));
  if (features.empty()) return 0;
  absl::MutexLock lock(&mu_);
  Transaction txn(db_.get());
  RETURN_IF_ERROR(txn.Begin());
  RETURN_IF_ERROR(CheckStoredDimension(*db_, encoder, features[0].values.size()));
  const int64_t now = NowNs();
  for (size_t i = 0; i < features.size(); ++i) RETURN_IF_ERROR(UpsertFeatureVector(*db_, encoder, features[i], i, now));
  RETURN_IF_ERROR(txn.Commit());
  return static_cast<int>(features.size());
}

absl::StatusOr<FeatureLookup> Store::GetFeatures(const FeatureKey& encoder, const std::vector<int64_t>& frame_ids) {
  RETURN_IF_ERROR(ValidateFeatureKey(encoder, "get_features"));
  absl::MutexLock lock(&mu_);
  FeatureLookup out;
  for (int64_t id : frame_ids) {
    ASSIGN_OR_RETURN(Statement q, db_->Prepare("SELECT dim, vector FROM features WHERE frame_id = ? AND "
                                               "encoder_id = ? AND encoder_version = ?"));
    q.BindInt64(1, id);
    q.BindText(2, encoder.encoder_id);
    q.BindText(3, encoder.encoder_version);
    ASSIGN_OR_RETURN(bool row, q.Step());
    if (!row) {
      out.missing_frame_ids.push_back(id);
      continue;
    }
    const int64_t dim = q.ColumnInt64(0);
    const std::string blob = q.ColumnBlob(1);
    if (dim < 0 || blob.size() != sizeof(float) * static_cast<size_t>(dim))
      return absl::DataLossError(absl::StrCat("cached features of frame ", id, " hold ", blob.size(),
                                              " bytes for dimension ", dim));
    FrameFeatureVector& f = out.found.emplace_back();
    f.frame_id = id;
    f.values.resize(static_cast<size_t>(dim));
    if (!blob.empty()) std::memcpy(f.values.data(), blob.data(), blob.size());
  }
  return out;
}

}  // namespace concepttree::store
