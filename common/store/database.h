// A small SQLite adapter in the style of Chromium's sql/ and SQLiteCpp: one `Database` per
// connection configured by an options struct, prepared statements cached by SQL text and
// reset after each use, typed binds and column reads, and an RAII `Transaction` that rolls
// back unless committed. Every SQLite error becomes an absl::Status whose code says what the
// caller can do about it (see `SqliteStatus`) and whose message names the statement.
//
//   ASSIGN_OR_RETURN(std::unique_ptr<Database> db, Database::Open({.path = ":memory:"}));
//   RETURN_IF_ERROR(db->Execute("CREATE TABLE t (id INTEGER PRIMARY KEY, name TEXT)"));
//   Transaction txn(db.get());
//   RETURN_IF_ERROR(txn.Begin());
//   {
//     ASSIGN_OR_RETURN(Statement insert, db->Prepare("INSERT INTO t (name) VALUES (?)"));
//     insert.BindText(1, "door_open");
//     RETURN_IF_ERROR(insert.Run());
//   }  // the cached statement is reset here and can be reused
//   RETURN_IF_ERROR(txn.Commit());
//   ASSIGN_OR_RETURN(Statement q, db->Prepare("SELECT id, name FROM t ORDER BY id"));
//   while (true) {
//     ASSIGN_OR_RETURN(bool row, q.Step());
//     if (!row) break;
//     int64_t id = q.ColumnInt64(0);
//     std::string name = q.ColumnText(1);
//   }
//
// Thread-safety: a Database and its Statements are NOT thread-safe; use one connection from
// one thread at a time (the Store serialises every call with a mutex). Statements must not
// outlive their Database.
#pragma once

#include <cstdint>
#include <map>
#include <optional>
#include <memory>
#include <string>
#include <string_view>

#include "absl/status/status.h"
#include "absl/status/statusor.h"

struct sqlite3;
struct sqlite3_stmt;

namespace concepttree::store {

inline constexpr char kInMemoryPath[] = ":memory:";

struct DatabaseOptions {
  // File path, or ":memory:" for a private in-memory database (tests).
  std::string path = kInMemoryPath;
  // Write-ahead logging: readers do not block the writer. Ignored for ":memory:".
  bool wal = true;
  // Enforce FOREIGN KEY clauses (SQLite's default is off).
  bool foreign_keys = true;
  // How long a statement waits for another connection's lock before failing with
  // UNAVAILABLE, milliseconds.
  int busy_timeout_ms = 5000;
  // NORMAL is durable against application crashes and, with WAL, consistent after a power
  // loss (the last commits may be lost); FULL also survives power loss at a cost per commit.
  enum class Synchronous { kNormal, kFull };
  Synchronous synchronous = Synchronous::kNormal;
  // Open read-only (no schema changes, no writes).
  bool read_only = false;
  // Cap on the database file's size in bytes (PRAGMA max_page_count, rounded down to whole
  // pages); a write that would grow it further fails with RESOURCE_EXHAUSTED as a full disk
  // does, and leaves nothing behind. 0: no cap.
  int64_t max_bytes = 0;
};

class Database;

// Maps an SQLite result code (extended codes preferred) to a Status code and message.
// Constraint violations: UNIQUE / PRIMARY KEY → ALREADY_EXISTS; FOREIGN KEY, CHECK, NOT NULL
// and trigger aborts → FAILED_PRECONDITION; BUSY / LOCKED → UNAVAILABLE (retry);
// FULL → RESOURCE_EXHAUSTED; CORRUPT / NOTADB → DATA_LOSS; READONLY, CANTOPEN → FAILED_PRECONDITION;
// anything else → INTERNAL. `context` (e.g. the SQL) is appended to the message.
absl::Status SqliteStatus(int result_code, std::string_view sqlite_message, std::string_view context);

// A prepared statement borrowed from the Database's cache (or owned, when the cached one is
// busy). Move-only. Destruction resets it and clears its bindings. Bind indexes are 1-based,
// column indexes 0-based, as in SQLite. A failed bind is reported by the next Step / Run.
class Statement {
 public:
  Statement(Statement&& other) noexcept;
  Statement& operator=(Statement&& other) noexcept;
  Statement(const Statement&) = delete;
  Statement& operator=(const Statement&) = delete;
  ~Statement();

  void BindInt64(int index, int64_t value);
  void BindInt(int index, int value) { BindInt64(index, value); }
  void BindBool(int index, bool value) { BindInt64(index, value ? 1 : 0); }
  void BindDouble(int index, double value);
  void BindText(int index, std::string_view value);
  void BindBlob(int index, std::string_view bytes);
  void BindNull(int index);
  // Binds NULL for an empty string (optional foreign keys), the text otherwise.
  void BindTextOrNull(int index, std::string_view value);

  // Advances: true when a row is available, false when done. Errors are mapped with
  // SqliteStatus and name the SQL.
  absl::StatusOr<bool> Step();
  // Steps to completion, expecting no result rows (INSERT / UPDATE / DELETE / DDL).
  absl::Status Run();
  // Back to the start, bindings kept.
  void Reset();

  int64_t ColumnInt64(int col) const;
  int ColumnInt(int col) const { return static_cast<int>(ColumnInt64(col)); }
  bool ColumnBool(int col) const { return ColumnInt64(col) != 0; }
  double ColumnDouble(int col) const;
  std::string ColumnText(int col) const;  // "" for NULL
  std::string ColumnBlob(int col) const;  // "" for NULL
  bool ColumnIsNull(int col) const;

  const std::string& sql() const { return sql_; }

 private:
  friend class Database;
  Statement(Database* db, sqlite3_stmt* stmt, std::string sql, bool cached);
  void Release();
  void RecordBindError(int rc, int index);

  Database* db_ = nullptr;
  sqlite3_stmt* stmt_ = nullptr;
  std::string sql_;
  bool cached_ = false;
  absl::Status bind_status_;
};

class Database {
 public:
  // Opens (creating if needed) and configures the connection: foreign keys, busy timeout,
  // journal mode and synchronous level. Fails with a message naming the path.
  static absl::StatusOr<std::unique_ptr<Database>> Open(const DatabaseOptions& options);
  ~Database();
  Database(const Database&) = delete;
  Database& operator=(const Database&) = delete;

  // Runs one or more SQL statements without parameters or results (DDL, PRAGMA).
  absl::Status Execute(const std::string& sql);

  // A prepared statement for `sql`, compiled once per connection and reused. If the cached
  // statement is still in use (a nested query with the same text), a fresh one is compiled.
  absl::StatusOr<Statement> Prepare(const std::string& sql);

  // PRAGMA integrity_check: OK, or DATA_LOSS with the first problems SQLite lists.
  absl::Status CheckIntegrity();
  // A consistent copy of the whole database at `path` through SQLite's online backup API
  // (other connections may go on writing; the copy is of one moment). Written to
  // `path`.tmp, fsync'ed and renamed, so `path` is never a half copy.
  absl::Status BackupTo(const std::string& path);

  int64_t LastInsertRowId() const;
  // Rows changed by the last INSERT / UPDATE / DELETE.
  int Changes() const;
  // Whether a transaction is open on this connection.
  bool InTransaction() const;
  bool IsInMemory() const { return options_.path == kInMemoryPath || options_.path.empty(); }
  const DatabaseOptions& options() const { return options_; }
  // Number of statements in the cache (tests).
  size_t CachedStatementCount() const { return cache_.size(); }
  // Commits made at synchronous = FULL: those of Durability::kPowerLoss transactions, and every
  // commit when the database's level is FULL (tests, the store's health).
  int64_t full_sync_commits() const { return full_sync_commits_; }

 private:
  friend class Statement;
  explicit Database(DatabaseOptions options) : options_(std::move(options)) {}
  void ReturnToCache(const std::string& sql);

  friend class Transaction;
  // PRAGMA synchronous for the commits that follow; a no-op at the level already set.
  absl::Status SetSynchronous(DatabaseOptions::Synchronous level);

  DatabaseOptions options_;
  std::optional<DatabaseOptions::Synchronous> synchronous_now_;  // unset until the first PRAGMA
  int64_t full_sync_commits_ = 0;
  sqlite3* db_ = nullptr;
  struct CacheEntry {
    sqlite3_stmt* stmt = nullptr;
    bool in_use = false;
  };
  std::map<std::string, CacheEntry, std::less<>> cache_;
};

// BEGIN IMMEDIATE ... COMMIT, rolled back on destruction unless committed. IMMEDIATE takes
// the write lock up front, so two writers never deadlock upgrading a read lock.
// Transactions do not nest: Begin fails with FAILED_PRECONDITION inside another one.
// How a transaction's COMMIT reaches the disk.
enum class Durability {
  kDatabaseDefault,  // the database's synchronous level (NORMAL unless the options say FULL)
  kPowerLoss,        // synchronous = FULL for this commit: on disk when Commit returns, whatever
                     // the database's level (commands, decisions, overrides: docs/STORE.md)
};

class Transaction {
 public:
  explicit Transaction(Database* db, Durability durability = Durability::kDatabaseDefault)
      : db_(db), durability_(durability) {}
  ~Transaction();
  Transaction(const Transaction&) = delete;
  Transaction& operator=(const Transaction&) = delete;

  absl::Status Begin();
  absl::Status Commit();
  // Explicit rollback; safe to call when nothing is open.
  void Rollback();
  bool is_open() const { return open_; }

 private:
  // Back to the database's own level after a kPowerLoss transaction.
  void RestoreSynchronous();

  Database* db_;
  Durability durability_;
  bool open_ = false;
};

}  // namespace concepttree::store
