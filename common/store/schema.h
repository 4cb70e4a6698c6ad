// The store's schema as ordered migrations, and the code that applies them.
//
// A database records every applied migration as a row of `schema_version`; its version is
// the largest one. ApplyMigrations runs the missing ones in order, each in its own
// transaction (so a crash leaves the database at a whole version), and refuses a database
// whose version is newer than the newest migration the code knows.
//
//   ASSIGN_OR_RETURN(std::unique_ptr<Database> db, Database::Open(options));
//   RETURN_IF_ERROR(ApplyMigrations(*db));               // idempotent
//   ASSIGN_OR_RETURN(int v, SchemaVersion(*db));         // == kStoreSchemaVersion
//
// Adding a migration: append {version N+1, description, SQL} to StoreMigrations(), bump
// kStoreSchemaVersion, never edit a released migration.
//
// Thread-safety: functions over a Database, which is not thread-safe.
#pragma once

#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "common/store/database.h"

namespace concepttree::store {

struct Migration {
  int version = 0;
  std::string description;
  std::string sql;  // one or more statements
};

inline constexpr int kStoreSchemaVersion = 6;

// The store's migrations, versions 1..kStoreSchemaVersion in order.
const std::vector<Migration>& StoreMigrations();

// 0 for a database without a schema_version table.
absl::StatusOr<int> SchemaVersion(Database& db);

// Applies the missing migrations of `migrations` (strictly increasing from 1).
// FAILED_PRECONDITION when the database is newer than the last migration, or holds tables
// but no schema_version (not a ConceptTree store).
absl::Status ApplyMigrations(Database& db, const std::vector<Migration>& migrations = StoreMigrations());

}  // namespace concepttree::store
