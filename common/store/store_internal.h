// Helpers shared by the Store's translation units (store.cc, concept_sets.cc, episodes.cc,
// labels_features.cc, models.cc, decisions.cc, audit.cc, commands.cc, episode_import.cc).
// Internal to ct_store: not installed, not for callers of Store.
//
// Thread-safety: the functions that take a Database run on the caller's connection; the
// Store calls them with its mutex held.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "common/store/database.h"
#include "concepttree/v1/store.pb.h"
#include "google/protobuf/message.h"
#include "google/protobuf/timestamp.pb.h"

namespace concepttree::store::internal {

// Timestamps are stored as INTEGER nanoseconds since the Unix epoch.
int64_t ToNs(const google::protobuf::Timestamp& t);
void SetTime(int64_t ns, google::protobuf::Timestamp* t);

// Quotes a user-supplied id for messages: 'ep-1'.
std::string Q(const std::string& s);

// `s` with "what: " before its message (OK stays OK).
absl::Status Prefix(const absl::Status& s, const std::string& what);

// Whether a query with one bound parameter (text / integer) returns a row.
absl::StatusOr<bool> Exists(Database& db, const std::string& sql, const std::string& key);
absl::StatusOr<bool> ExistsId(Database& db, const std::string& sql, int64_t key);
// Steps a prepared query to its end and returns its first column's text, row by row.
absl::StatusOr<std::vector<std::string>> FirstColumnTexts(Statement& q);

// read(key) for each key, in order; the first failure is returned. The list methods read
// their ids under one statement, then each record with its own reader.
template <typename Read>
auto ReadEach(const std::vector<std::string>& keys, Read read)
    -> absl::StatusOr<std::vector<typename decltype(read(keys.front()))::value_type>> {
  std::vector<typename decltype(read(keys.front()))::value_type> out;
  out.reserve(keys.size());
  for (const std::string& key : keys) {
    auto one = read(key);
    if (!one.ok()) return one.status();
    out.push_back(*std::move(one));
  }
  return out;
}

// Parses a stored serialized proto; DATA_LOSS naming `what` when it does not parse.
absl::Status ParseBlob(const std::string& bytes, google::protobuf::Message* m, const std::string& what);

// Decision rows (decisions.cc, audit.cc): the columns DecisionFromRow reads, from
// `decisions d`, `intervened` derived from the interventions table.
extern const char kDecisionColumns[];
// One decision from a row of kDecisionColumns, without its leaf distribution.
absl::StatusOr<v1::Decision> DecisionFromRow(const Statement& q);
// Appends the decision's stored leaf distribution, in position order.
absl::Status FillLeafDistribution(Database& db, v1::Decision* d);

}  // namespace concepttree::store::internal
