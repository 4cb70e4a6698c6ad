#include "common/store/database.h"

#include <sqlite3.h>

#include <algorithm>
#include <utility>

#include <cstdio>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "common/util/csv.h"
#include "common/util/status_macros.h"

namespace concepttree::store {
namespace {

// Long SQL makes unreadable messages; the first line or so is enough to find the statement.
std::string ShortSql(std::string_view sql) {
  std::string s(sql.substr(0, 120));
  for (char& c : s)
    if (c == '\n' || c == '\t') c = ' ';
  if (sql.size() > 120) s += "...";
  return s;
}

}  // namespace

absl::Status SqliteStatus(int rc, std::string_view sqlite_message, std::string_view context) {
  const std::string msg = absl::StrCat("sqlite: ", std::string(sqlite_message),
                                       context.empty() ? "" : " [", std::string(context),
                                       context.empty() ? "" : "]");
  switch (rc) {
    case SQLITE_CONSTRAINT_UNIQUE:
    case SQLITE_CONSTRAINT_PRIMARYKEY:
    case SQLITE_CONSTRAINT_ROWID:
      return absl::AlreadyExistsError(msg);
    case SQLITE_CONSTRAINT_FOREIGNKEY:
    case SQLITE_CONSTRAINT_CHECK:
    case SQLITE_CONSTRAINT_NOTNULL:
    case SQLITE_CONSTRAINT_TRIGGER:
      return absl::FailedPreconditionError(msg);
    default:
      break;
  }
  switch (rc & 0xff) {
    case SQLITE_CONSTRAINT:
    case SQLITE_READONLY:
    case SQLITE_CANTOPEN:
    case SQLITE_PERM:
    case SQLITE_AUTH:
      return absl::FailedPreconditionError(msg);
    case SQLITE_BUSY:
    case SQLITE_LOCKED:
      return absl::UnavailableError(absl::StrCat(msg, " (database is locked by another connection; retry)"));
    case SQLITE_FULL:
      return absl::ResourceExhaustedError(msg);
    case SQLITE_CORRUPT:
    case SQLITE_NOTADB:
      return absl::DataLossError(msg);
    case SQLITE_TOOBIG:
    case SQLITE_RANGE:
    case SQLITE_MISMATCH:
      return absl::InvalidArgumentError(msg);
    case SQLITE_NOMEM:
      return absl::ResourceExhaustedError(msg);
    case SQLITE_IOERR:
      return absl::UnavailableError(msg);
    default:
      return absl::InternalError(msg);
  }
}

// ---------------------------------------------------------------------------------------
// Statement

Statement::Statement(Database* db, sqlite3_stmt* stmt, std::string sql, bool cached)
    : db_(db), stmt_(stmt), sql_(std::move(sql)), cached_(cached) {}

Statement::Statement(Statement&& o) noexcept
    : db_(std::exchange(o.db_, nullptr)),
      stmt_(std::exchange(o.stmt_, nullptr)),
      sql_(std::move(o.sql_)),
      cached_(o.cached_),
      bind_status_(std::move(o.bind_status_)) {}

Statement& Statement::operator=(Statement&& o) noexcept {
  if (this != &o) {
    Release();
    db_ = std::exchange(o.db_, nullptr);
    stmt_ = std::exchange(o.stmt_, nullptr);
    sql_ = std::move(o.sql_);
    cached_ = o.cached_;
    bind_status_ = std::move(o.bind_status_);
  }
  return *this;
}

Statement::~Statement() { Release(); }

void Statement::Release() {
  if (stmt_ == nullptr) return;
  sqlite3_reset(stmt_);
  sqlite3_clear_bindings(stmt_);
  if (cached_) {
    db_->ReturnToCache(sql_);
  } else {
    sqlite3_finalize(stmt_);
  }
  stmt_ = nullptr;
  db_ = nullptr;
}

void Statement::RecordBindError(int rc, int index) {
  if (rc == SQLITE_OK || !bind_status_.ok()) return;
  bind_status_ = SqliteStatus(rc, sqlite3_errstr(rc), absl::StrCat("bind #", index, " of ", ShortSql(sql_)));
}

void Statement::BindInt64(int index, int64_t value) {
  RecordBindError(sqlite3_bind_int64(stmt_, index, value), index);
}
void Statement::BindDouble(int index, double value) {
  RecordBindError(sqlite3_bind_double(stmt_, index, value), index);
}
void Statement::BindText(int index, std::string_view value) {
  RecordBindError(sqlite3_bind_text64(stmt_, index, value.data(), value.size(), SQLITE_TRANSIENT, SQLITE_UTF8),
                  index);
}
void Statement::BindBlob(int index, std::string_view bytes) {
  // A zero-length blob must still be a BLOB, not NULL: give SQLite a non-null pointer.
  static const char kEmpty = 0;
  RecordBindError(
      sqlite3_bind_blob64(stmt_, index, bytes.empty() ? &kEmpty : bytes.data(), bytes.size(), SQLITE_TRANSIENT),
      index);
}
void Statement::BindNull(int index) { RecordBindError(sqlite3_bind_null(stmt_, index), index); }
void Statement::BindTextOrNull(int index, std::string_view value) {
  if (value.empty()) {
    BindNull(index);
  } else {
    BindText(index, value);
  }
}

absl::StatusOr<bool> Statement::Step() {
  if (!bind_status_.ok()) return bind_status_;
  const int rc = sqlite3_step(stmt_);
  if (rc == SQLITE_ROW) return true;
  if (rc == SQLITE_DONE) return false;
  // sqlite3_step returns the extended code when extended result codes are enabled.
  return SqliteStatus(rc, sqlite3_errmsg(sqlite3_db_handle(stmt_)), ShortSql(sql_));
}

absl::Status Statement::Run() {
  absl::StatusOr<bool> row = Step();
  if (!row.ok()) return row.status();
  if (*row) return absl::InternalError(absl::StrCat("statement returned rows where none were expected: ", ShortSql(sql_)));
  return absl::OkStatus();
}

void Statement::Reset() { sqlite3_reset(stmt_); }

int64_t Statement::ColumnInt64(int col) const { return sqlite3_column_int64(stmt_, col); }
double Statement::ColumnDouble(int col) const { return sqlite3_column_double(stmt_, col); }
bool Statement::ColumnIsNull(int col) const { return sqlite3_column_type(stmt_, col) == SQLITE_NULL; }

std::string Statement::ColumnText(int col) const {
  const unsigned char* p = sqlite3_column_text(stmt_, col);
  if (p == nullptr) return {};
  return std::string(reinterpret_cast<const char*>(p), static_cast<size_t>(sqlite3_column_bytes(stmt_, col)));
}

std::string Statement::ColumnBlob(int col) const {
  const void* p = sqlite3_column_blob(stmt_, col);
  if (p == nullptr) return {};
  return std::string(static_cast<const char*>(p), static_cast<size_t>(sqlite3_column_bytes(stmt_, col)));
}

// ---------------------------------------------------------------------------------------
// Database

absl::StatusOr<std::unique_ptr<Database>> Database::Open(const DatabaseOptions& options) {
  if (options.busy_timeout_ms < 0)
    return absl::InvalidArgumentError(absl::StrCat("busy_timeout_ms must be >= 0, got ", options.busy_timeout_ms));
  std::unique_ptr<Database> db(new Database(options));
  if (db->options_.path.empty()) db->options_.path = kInMemoryPath;
  const std::string& path = db->options_.path;
  const int flags = (options.read_only ? SQLITE_OPEN_READONLY : SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE) |
                    SQLITE_OPEN_NOMUTEX;
  const int rc = sqlite3_open_v2(path.c_str(), &db->db_, flags, nullptr);
  if (rc != SQLITE_OK) {
    absl::Status s = SqliteStatus(rc, db->db_ ? sqlite3_errmsg(db->db_) : sqlite3_errstr(rc),
                                  absl::StrCat("opening ", path));
    return absl::Status(s.code(), absl::StrCat("cannot open database '", path,
                                               "' (does its directory exist and is it writable?): ", s.message()));
  }
  sqlite3_extended_result_codes(db->db_, 1);
  sqlite3_busy_timeout(db->db_, options.busy_timeout_ms);

  // The header check: a file that is not a database fails here instead of on first use.
  if (absl::Status s = db->Execute("SELECT count(*) FROM sqlite_schema"); !s.ok())
    return absl::Status(s.code(), absl::StrCat("'", path, "' is not a usable SQLite database: ", s.message()));

  if (absl::Status s = db->Execute(options.foreign_keys ? "PRAGMA foreign_keys = ON" : "PRAGMA foreign_keys = OFF");
      !s.ok())
    return s;
  if (!db->IsInMemory() && options.wal && !options.read_only) {
    absl::StatusOr<Statement> mode = db->Prepare("PRAGMA journal_mode = WAL");
    if (!mode.ok()) return mode.status();
    absl::StatusOr<bool> row = mode->Step();
    if (!row.ok()) return row.status();
    const std::string got = *row ? mode->ColumnText(0) : "";
    if (got != "wal")
      return absl::FailedPreconditionError(
          absl::StrCat("cannot switch '", path, "' to WAL journal mode (got '", got,
                       "'); is it on a network file system?"));
  }
  if (absl::Status s = db->SetSynchronous(options.synchronous); !s.ok()) return s;
  if (options.max_bytes < 0)
    return absl::InvalidArgumentError(absl::StrCat("max_bytes must be >= 0 (0 = no cap), got ", options.max_bytes));
  if (options.max_bytes > 0) {
    ASSIGN_OR_RETURN(Statement size, db->Prepare("PRAGMA page_size"));
    ASSIGN_OR_RETURN(bool row, size.Step());
    const int64_t page = row ? size.ColumnInt64(0) : 4096;
    size.Reset();
    const int64_t pages = std::max<int64_t>(1, options.max_bytes / page);
    if (absl::Status s = db->Execute(absl::StrCat("PRAGMA max_page_count = ", pages)); !s.ok()) return s;
  }
  return db;
}

absl::Status Database::SetSynchronous(DatabaseOptions::Synchronous level) {
  if (level == synchronous_now_) return absl::OkStatus();
  absl::Status s = Execute(level == DatabaseOptions::Synchronous::kFull ? "PRAGMA synchronous = FULL"
                                                                         : "PRAGMA synchronous = NORMAL");
  if (s.ok()) synchronous_now_ = level;
  return s;
}

absl::Status Database::CheckIntegrity() {
  ASSIGN_OR_RETURN(Statement q, Prepare("PRAGMA integrity_check(5)"));
  std::vector<std::string> problems;
  while (true) {
    ASSIGN_OR_RETURN(bool row, q.Step());
    if (!row) break;
    problems.push_back(q.ColumnText(0));
  }
  if (problems.size() == 1 && problems[0] == "ok") return absl::OkStatus();
  return absl::DataLossError(absl::StrCat("'", options_.path, "' fails PRAGMA integrity_check: ",
                                          absl::StrJoin(problems, "; ")));
}

absl::Status Database::BackupTo(const std::string& path) {
  const std::string tmp = path + ".tmp";
  std::remove(tmp.c_str());
  sqlite3* dest = nullptr;
  int rc = sqlite3_open_v2(tmp.c_str(), &dest, SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE, nullptr);
  const auto fail = [&](const std::string& what) {
    const std::string message = dest ? sqlite3_errmsg(dest) : "out of memory";
    if (dest) sqlite3_close_v2(dest);
    std::remove(tmp.c_str());
    return absl::UnavailableError(absl::StrCat("backup of '", options_.path, "' to '", path, "': ", what, ": ", message));
  };
  if (rc != SQLITE_OK) return fail("cannot create the copy");
  sqlite3_backup* b = sqlite3_backup_init(dest, "main", db_, "main");
  if (b == nullptr) return fail("cannot start");
  do {
    rc = sqlite3_backup_step(b, 256);
    if (rc == SQLITE_BUSY || rc == SQLITE_LOCKED) sqlite3_sleep(10);
  } while (rc == SQLITE_OK || rc == SQLITE_BUSY || rc == SQLITE_LOCKED);
  const int finished = sqlite3_backup_finish(b);
  if (rc != SQLITE_DONE || finished != SQLITE_OK) return fail("copy failed");
  if (sqlite3_close_v2(dest) != SQLITE_OK) {
    dest = nullptr;
    std::remove(tmp.c_str());
    return absl::UnavailableError(absl::StrCat("backup to '", path, "': cannot close the copy"));
  }
  dest = nullptr;
  return util::CommitFileDurably(tmp, path);
}

Database::~Database() {
  for (auto& [sql, entry] : cache_) sqlite3_finalize(entry.stmt);
  cache_.clear();
  if (db_ != nullptr) sqlite3_close_v2(db_);
}

absl::Status Database::Execute(const std::string& sql) {
  char* err = nullptr;
  const int rc = sqlite3_exec(db_, sql.c_str(), nullptr, nullptr, &err);
  if (rc == SQLITE_OK) return absl::OkStatus();
  const std::string message = err ? err : sqlite3_errmsg(db_);
  sqlite3_free(err);
  return SqliteStatus(sqlite3_extended_errcode(db_), message, ShortSql(sql));
}

absl::StatusOr<Statement> Database::Prepare(const std::string& sql) {
  auto it = cache_.find(sql);
  if (it != cache_.end() && !it->second.in_use) {
    it->second.in_use = true;
    return Statement(this, it->second.stmt, sql, /*cached=*/true);
  }
  sqlite3_stmt* stmt = nullptr;
  const int rc = sqlite3_prepare_v3(db_, sql.c_str(), static_cast<int>(sql.size()),
                                    SQLITE_PREPARE_PERSISTENT, &stmt, nullptr);
  if (rc != SQLITE_OK) return SqliteStatus(sqlite3_extended_errcode(db_), sqlite3_errmsg(db_), ShortSql(sql));
  if (stmt == nullptr) return absl::InvalidArgumentError(absl::StrCat("empty SQL statement: '", ShortSql(sql), "'"));
  if (it != cache_.end()) return Statement(this, stmt, sql, /*cached=*/false);
  cache_.emplace(sql, CacheEntry{stmt, true});
  return Statement(this, stmt, sql, /*cached=*/true);
}

void Database::ReturnToCache(const std::string& sql) {
  if (auto it = cache_.find(sql); it != cache_.end()) it->second.in_use = false;
}

int64_t Database::LastInsertRowId() const { return sqlite3_last_insert_rowid(db_); }
int Database::Changes() const { return sqlite3_changes(db_); }
bool Database::InTransaction() const { return sqlite3_get_autocommit(db_) == 0; }

// ---------------------------------------------------------------------------------------
// Transaction

Transaction::~Transaction() { Rollback(); }

absl::Status Transaction::Begin() {
  if (open_) return absl::FailedPreconditionError("transaction already begun");
  if (db_->InTransaction())
    return absl::FailedPreconditionError("a transaction is already open on this connection; transactions do not nest");
  if (durability_ == Durability::kPowerLoss) {
    // Set outside the transaction; it applies to this transaction's COMMIT.
    if (absl::Status s = db_->SetSynchronous(DatabaseOptions::Synchronous::kFull); !s.ok()) return s;
  }
  absl::Status s = db_->Execute("BEGIN IMMEDIATE");
  if (!s.ok()) {
    RestoreSynchronous();
    return s;
  }
  open_ = true;
  return absl::OkStatus();
}

absl::Status Transaction::Commit() {
  if (!open_) return absl::FailedPreconditionError("commit without an open transaction");
  absl::Status s = db_->Execute("COMMIT");
  if (!s.ok()) {
    Rollback();
    return s;
  }
  open_ = false;
  if (db_->synchronous_now_ == DatabaseOptions::Synchronous::kFull) ++db_->full_sync_commits_;
  RestoreSynchronous();
  return absl::OkStatus();
}

void Transaction::Rollback() {
  if (!open_) return;
  open_ = false;
  // Harmless if SQLite already rolled back on its own (e.g. after SQLITE_FULL).
  if (db_->InTransaction()) (void)db_->Execute("ROLLBACK");
  RestoreSynchronous();
}

void Transaction::RestoreSynchronous() {
  // A failure leaves the connection at FULL: slower commits, never less durable ones.
  if (durability_ == Durability::kPowerLoss) (void)db_->SetSynchronous(db_->options().synchronous);
}

}  // namespace concepttree::store
