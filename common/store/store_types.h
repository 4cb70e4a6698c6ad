// Plain argument and result types of the Store's library API (common/store/store.h), for
// the calls whose RPC messages are envelopes rather than domain objects. The gRPC service
// (services/store/store_service.cc) translates its requests and responses to and from them;
// C++ callers of Store use them directly.
//
//   FrameQuery q{.episode_id = "ep-1", .decision_frames_only = true};
//   RETURN_IF_ERROR(store->ListFrames(q, [](const v1::Frame& f) { ...; return absl::OkStatus(); }));
//
//   AuditQuery audit{.concept_on_path = "fridge_door_open", .mismatch_only = true};
//   RETURN_IF_ERROR(store->Audit(audit, [](const AuditPage& page) { ...; return absl::OkStatus(); }));
//
//   const FeatureKey encoder{.encoder_id = "classic", .encoder_version = "1"};
//   ASSIGN_OR_RETURN(int stored, store->PutFeatures(encoder, {{.frame_id = 7, .values = {0.5f, 1.0f}}}));
//   ASSIGN_OR_RETURN(FeatureLookup got, store->GetFeatures(encoder, {7, 8}));   // got.missing_frame_ids = {8}
//
// The validation functions are the ones Store applies (INVALID_ARGUMENT naming the field);
// callers may run them to fail early.
//
// Every member has a default initializer, so designated initializers may leave any out
// (no -Wmissing-field-initializers).
//
// Thread-safety: plain values; the functions are pure.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "concepttree/v1/common.pb.h"

namespace concepttree::store {

// Which frames ListFrames streams: those of one episode, in (sequence, frame_id) order.
struct FrameQuery {
  // Required: the episode whose frames to list.
  std::string episode_id{};
  // Include the image bytes (re-checked against their SHA-256); otherwise metadata only.
  bool with_images = false;
  // Only decision frames: the first frame of each skill window (window_index 0). Frames
  // outside any window have no window index and are never decision frames.
  bool decision_frames_only = false;

  bool operator==(const FrameQuery&) const = default;
};

// The encoder half of a feature-cache key (the other half is the frame): features of one
// encoder version all have the same dimension; a changed encoder needs a new version.
struct FeatureKey {
  std::string encoder_id{};       // required, e.g. "classic"
  std::string encoder_version{};  // required, e.g. "1"

  bool operator==(const FeatureKey&) const = default;
};

// The cache key of a VLM label answer: the same image asked with the same concept set, model
// and prompt gets the same answer.
struct LabelAnswerKey {
  std::string task{};
  std::string image_sha256{};
  int concept_set_version = 0;
  std::string model{};
  std::string prompt_version{};
};

// The cached feature vector of one frame.
struct FrameFeatureVector {
  int64_t frame_id = 0;       // > 0
  std::vector<float> values{};  // non-empty, finite

  bool operator==(const FrameFeatureVector&) const = default;
};

// GetFeatures' answer: the vectors found, in request order, and the requested frames that
// have none for the encoder version (also in request order).
struct FeatureLookup {
  std::vector<FrameFeatureVector> found{};
  std::vector<int64_t> missing_frame_ids{};

  bool operator==(const FeatureLookup&) const = default;
};

// Which decisions Audit returns: every set member narrows the result.
struct AuditQuery {
  // With or without an operator's intervention.
  enum class Intervened { kEither, kYes, kNo };

  std::string episode_id{};
  std::string robot_id{};
  std::optional<int64_t> since_ns{};  // decisions at or after this time (ns since the epoch)
  std::optional<int64_t> until_ns{};  // decisions before this time
  std::string model_version{};
  std::string predicted_skill{};
  std::string expected_skill{};
  bool mismatch_only = false;    // expected skill known and different from the prediction
  std::string concept_on_path{};  // the path tests this concept (either copy)
  Intervened intervened = Intervened::kEither;
  int page_size = 0;  // 0: 100; at most 1000
  int limit = 0;      // at most this many decisions in all; 0: no limit

  bool operator==(const AuditQuery&) const = default;
};

// One page of an audit, oldest decision first.
struct AuditPage {
  std::vector<v1::Decision> decisions{};
  int page = 0;       // 0-based
  bool last = false;  // no page follows
};

// page_size and limit >= 0, since not after until. Messages name the field as
// "audit.page_size".
absl::Status ValidateAuditQuery(const AuditQuery& query);

// episode_id set. Messages name the field as "list_frames.episode_id".
absl::Status ValidateFrameQuery(const FrameQuery& query);
// encoder_id and encoder_version set. `call` prefixes the field in messages
// ("put_features" → "put_features.encoder_id is empty").
absl::Status ValidateFeatureKey(const FeatureKey& key, const char* call);
// Every vector: frame_id > 0, values non-empty and finite, one dimension for all of them.
// Messages name the element ("features[2].values holds a non-finite value"). An empty
// batch is valid (nothing to store).
absl::Status ValidateFeatureVectors(const std::vector<FrameFeatureVector>& features);

}  // namespace concepttree::store
