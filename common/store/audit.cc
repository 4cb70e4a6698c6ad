// Store::Audit: decisions matching every set member of an AuditQuery, ordered by
// (time, decision_id), in pages read with keyset pagination. The store mutex is held while
// a page is read and released before the caller's callback runs.
#include <algorithm>
#include <string>
#include <utility>
#include <variant>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "common/store/store.h"
#include "common/store/store_internal.h"
#include "common/util/status_macros.h"

namespace concepttree::store {

using internal::DecisionFromRow;
using internal::FillLeafDistribution;
using internal::kDecisionColumns;
using internal::ToNs;

namespace {

constexpr int kDefaultAuditPageSize = 100;
constexpr int kMaxAuditPageSize = 1000;

// The filter as SQL. Filters become numbered parameters ?1..?N; the keyset cursor and the
// limit follow.
struct AuditSql {
  std::string first;  // the first page: LIMIT ?N+1
  std::string next;   // later pages: after the cursor (?N+1, ?N+2), LIMIT ?N+3
  std::vector<std::variant<int64_t, std::string>> binds;  // ?1..?N
};

AuditSql BuildAuditSql(const AuditQuery& f) {
  AuditSql out;
  std::string where = " WHERE 1 = 1";
  auto add = [&](const char* clause, std::variant<int64_t, std::string> value, const char* close = "") {
    out.binds.push_back(std::move(value));
    absl::StrAppend(&where, " AND ", clause, "?", out.binds.size(), close);
  };
  if (!f.episode_id.empty()) add("d.episode_id = ", f.episode_id);
  if (!f.robot_id.empty()) add("d.robot_id = ", f.robot_id);
  if (f.since_ns) add("d.time_ns >= ", *f.since_ns);
  if (f.until_ns) add("d.time_ns < ", *f.until_ns);
  if (!f.model_version.empty()) add("d.model_version = ", f.model_version);
  if (!f.predicted_skill.empty()) add("d.skill = ", f.predicted_skill);
  if (!f.expected_skill.empty()) add("d.expected_skill = ", f.expected_skill);
  if (f.mismatch_only) absl::StrAppend(&where, " AND d.expected_skill <> '' AND d.expected_skill <> d.skill");
  if (!f.concept_on_path.empty())
    add("EXISTS (SELECT 1 FROM decision_path_concepts p WHERE p.decision_id = d.decision_id AND p.concept_name = ",
        f.concept_on_path, ")");
  if (f.intervened == AuditQuery::Intervened::kYes) absl::StrAppend(&where, " AND EXISTS (SELECT 1 FROM interventions i WHERE i.decision_id = d.decision_id)");
  if (f.intervened == AuditQuery::Intervened::kNo)
    absl::StrAppend(&where, " AND NOT EXISTS (SELECT 1 FROM interventions i WHERE i.decision_id = d.decision_id)");
  const int n = static_cast<int>(out.binds.size());
  out.first = absl::StrCat("SELECT ", kDecisionColumns, " FROM decisions d", where,
                           absl::StrFormat(" ORDER BY d.time_ns, d.decision_id LIMIT ?%d", n + 1));
  out.next = absl::StrCat(
      "SELECT ", kDecisionColumns, " FROM decisions d", where,
      absl::StrFormat(" AND (d.time_ns, d.decision_id) > (?%d, ?%d) ORDER BY d.time_ns, d.decision_id LIMIT ?%d",
                      n + 1, n + 2, n + 3));
  return out;
}

// Where the previous page ended (unused for page 0).
struct AuditCursor {
  int64_t time_ns = 0;
  std::string decision_id;
};

// Reads up to `want` decisions (with their leaf distributions) of page `page` into `out`;
// `more` tells whether further decisions match. Runs with the store mutex held.
absl::Status ReadAuditPage(Database& db, const AuditSql& sql, int page, const AuditCursor& cursor, int64_t want,
                           AuditPage* out, bool* more) {
  const int n = static_cast<int>(sql.binds.size());
  ASSIGN_OR_RETURN(Statement q, db.Prepare(page == 0 ? sql.first : sql.next));
  for (int i = 0; i < n; ++i) {
    if (const auto* v = std::get_if<int64_t>(&sql.binds[i])) {
      q.BindInt64(i + 1, *v);
    } else {
      q.BindText(i + 1, std::get<std::string>(sql.binds[i]));
    }
  }
  if (page == 0) {
    q.BindInt64(n + 1, want + 1);
  } else {
    q.BindInt64(n + 1, cursor.time_ns);
    q.BindText(n + 2, cursor.decision_id);
    q.BindInt64(n + 3, want + 1);
  }
  *more = false;
  while (true) {
    ASSIGN_OR_RETURN(bool row, q.Step());
    if (!row) break;
    if (static_cast<int64_t>(out->decisions.size()) == want) {
      *more = true;
      break;
    }
    ASSIGN_OR_RETURN(out->decisions.emplace_back(), DecisionFromRow(q));
  }
  q.Reset();
  for (v1::Decision& d : out->decisions) RETURN_IF_ERROR(FillLeafDistribution(db, &d));
  return absl::OkStatus();
}

}  // namespace

absl::Status ValidateAuditQuery(const AuditQuery& q) {
  if (q.page_size < 0)
    return absl::InvalidArgumentError(absl::StrCat("audit.page_size must be >= 0 (0 = 100), got ", q.page_size));
  if (q.limit < 0)
    return absl::InvalidArgumentError(absl::StrCat("audit.limit must be >= 0 (0 = no limit), got ", q.limit));
  if (q.since_ns && q.until_ns && *q.since_ns > *q.until_ns)
    return absl::InvalidArgumentError("audit.since is after audit.until");
  return absl::OkStatus();
}

absl::Status Store::Audit(const AuditQuery& f, const std::function<absl::Status(const AuditPage&)>& on_page) {
  RETURN_IF_ERROR(ValidateAuditQuery(f));
  const int page_size = f.page_size == 0 ? kDefaultAuditPageSize : std::min(f.page_size, kMaxAuditPageSize);
  const AuditSql sql = BuildAuditSql(f);
  int64_t total = 0;
  AuditCursor cursor;
  for (int page = 0;; ++page) {
    int64_t want = page_size;
    if (f.limit > 0) want = std::min<int64_t>(want, f.limit - total);
    AuditPage out;
    out.page = page;
    bool more = false;
    {
      absl::MutexLock lock(&mu_);
      RETURN_IF_ERROR(ReadAuditPage(*db_, sql, page, cursor, want, &out, &more));
    }
    total += static_cast<int64_t>(out.decisions.size());
    const bool last = !more || (f.limit > 0 && total >= f.limit);
    out.last = last;
    if (!out.decisions.empty()) {
      const v1::Decision& tail = out.decisions.back();
      cursor.time_ns = ToNs(tail.time());
      cursor.decision_id = tail.decision_id();
    }
    RETURN_IF_ERROR(on_page(out));
    if (last) return absl::OkStatus();
  }
}

}  // namespace concepttree::store
