#include "common/store/schema.h"

#include "common/store/store.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "tests/store/store_test_util.h"

namespace concepttree::store {
namespace {

using ::testing::HasSubstr;

int CountRows(Database& db, const std::string& table) {
  auto q = db.Prepare("SELECT count(*) FROM " + table);
  EXPECT_TRUE(q.ok()) << q.status();
  EXPECT_TRUE(*q->Step());
  return q->ColumnInt(0);
}

TEST(Schema, MigrationsApplyOnceAndAreIdempotent) {
  auto db = Database::Open({});
  ASSERT_TRUE(db.ok());
  EXPECT_EQ(*SchemaVersion(**db), 0);
  ASSERT_TRUE(ApplyMigrations(**db).ok());
  EXPECT_EQ(*SchemaVersion(**db), kStoreSchemaVersion);
  EXPECT_EQ(CountRows(**db, "schema_version"), static_cast<int>(StoreMigrations().size()));
  ASSERT_TRUE(ApplyMigrations(**db).ok());
  EXPECT_EQ(*SchemaVersion(**db), kStoreSchemaVersion);
  EXPECT_EQ(CountRows(**db, "schema_version"), static_cast<int>(StoreMigrations().size()));
  EXPECT_EQ(StoreMigrations().back().version, kStoreSchemaVersion);
}

TEST(Schema, LaterMigrationsRunInOrderOnAnExistingDatabase) {
  auto db = Database::Open({});
  ASSERT_TRUE(db.ok());
  std::vector<Migration> ms = {{1, "one", "CREATE TABLE a (x INTEGER)"}};
  ASSERT_TRUE(ApplyMigrations(**db, ms).ok());
  ms.push_back({2, "two", "ALTER TABLE a ADD COLUMN y TEXT; CREATE TABLE b (z INTEGER)"});
  ms.push_back({3, "three", "INSERT INTO b SELECT count(*) FROM pragma_table_info('a')"});
  ASSERT_TRUE(ApplyMigrations(**db, ms).ok());
  ASSERT_TRUE(ApplyMigrations(**db, ms).ok());
  EXPECT_EQ(*SchemaVersion(**db), 3);
  auto q = (*db)->Prepare("SELECT z FROM b");
  ASSERT_TRUE(q.ok());
  ASSERT_TRUE(*q->Step());
  EXPECT_EQ(q->ColumnInt(0), 2);  // migration 3 saw migration 2's column
  EXPECT_EQ(CountRows(**db, "b"), 1);
}

TEST(Schema, FailedMigrationLeavesThePreviousVersion) {
  auto db = Database::Open({});
  ASSERT_TRUE(db.ok());
  std::vector<Migration> ms = {{1, "one", "CREATE TABLE a (x INTEGER)"},
                               {2, "broken", "CREATE TABLE c (x INTEGER); CREATE TABLE a (x INTEGER)"}};
  absl::Status s = ApplyMigrations(**db, ms);
  EXPECT_FALSE(s.ok());
  EXPECT_THAT(s.message(), HasSubstr("schema version 2"));
  EXPECT_EQ(*SchemaVersion(**db), 1);
  auto q = (*db)->Prepare("SELECT 1 FROM sqlite_schema WHERE name = 'c'");
  ASSERT_TRUE(q.ok());
  EXPECT_FALSE(*q->Step());
}

TEST(Schema, RejectsGapsInTheMigrationList) {
  auto db = Database::Open({});
  ASSERT_TRUE(db.ok());
  std::vector<Migration> ms = {{1, "one", "SELECT 1"}, {3, "three", "SELECT 1"}};
  EXPECT_EQ(ApplyMigrations(**db, ms).code(), absl::StatusCode::kInvalidArgument);
}

TEST(Schema, RefusesADatabaseNewerThanTheCode) {
  testing::TempDir dir;
  const std::string path = dir.file("store.db");
  {
    StoreOptions opt;
    opt.database.path = path;
    ASSERT_TRUE(Store::Open(opt).ok());
  }
  {
    DatabaseOptions opt;
    opt.path = path;
    auto db = Database::Open(opt);
    ASSERT_TRUE(db.ok());
    ASSERT_TRUE((*db)->Execute("INSERT INTO schema_version VALUES (99, 'from the future', 0)").ok());
    absl::Status s = ApplyMigrations(**db);
    EXPECT_EQ(s.code(), absl::StatusCode::kFailedPrecondition);
    EXPECT_THAT(s.message(), HasSubstr("schema version 99"));
  }
  StoreOptions opt;
  opt.database.path = path;
  auto store = Store::Open(opt);
  ASSERT_FALSE(store.ok());
  EXPECT_EQ(store.status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_THAT(store.status().message(), HasSubstr("upgrade"));
  EXPECT_THAT(store.status().message(), HasSubstr(path));
}

TEST(Schema, RefusesAForeignDatabase) {
  auto db = Database::Open({});
  ASSERT_TRUE(db.ok());
  ASSERT_TRUE((*db)->Execute("CREATE TABLE something_else (x INTEGER)").ok());
  absl::Status s = ApplyMigrations(**db);
  EXPECT_EQ(s.code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_THAT(s.message(), HasSubstr("not a ConceptTree store"));
}

TEST(Schema, FrozenConceptSetsAreImmutableInTheDatabaseItself) {
  auto db = Database::Open({});
  ASSERT_TRUE(db.ok());
  ASSERT_TRUE(ApplyMigrations(**db).ok());
  ASSERT_TRUE((*db)->Execute("INSERT INTO tasks VALUES ('cola', 0);"
                             "INSERT INTO concept_sets VALUES (1, 'cola', 1, 0, 0, 0);"
                             "INSERT INTO concepts VALUES (1, 0, 'cola_in_hand', '');"
                             "UPDATE concept_sets SET frozen = 1 WHERE concept_set_id = 1;")
                  .ok());
  for (const char* sql : {"UPDATE concepts SET name = 'x' WHERE concept_set_id = 1",
                          "INSERT INTO concepts VALUES (1, 1, 'new_concept', '')",
                          "DELETE FROM concepts WHERE concept_set_id = 1",
                          "UPDATE concept_sets SET frozen = 0 WHERE concept_set_id = 1",
                          "DELETE FROM concept_sets WHERE concept_set_id = 1"}) {
    absl::Status s = (*db)->Execute(sql);
    EXPECT_EQ(s.code(), absl::StatusCode::kFailedPrecondition) << sql;
    EXPECT_THAT(s.message(), HasSubstr("frozen")) << sql;
  }
}

TEST(Schema, AtMostOneActiveModelPerTaskInTheDatabaseItself) {
  auto db = Database::Open({});
  ASSERT_TRUE(db.ok());
  ASSERT_TRUE(ApplyMigrations(**db).ok());
  ASSERT_TRUE((*db)->Execute("INSERT INTO tasks VALUES ('cola', 0);"
                             "INSERT INTO models (model_version, task, created_ns, active, model_file) "
                             "VALUES ('cola-1', 'cola', 0, 1, x''), ('cola-2', 'cola', 0, 0, x'');")
                  .ok());
  EXPECT_EQ((*db)->Execute("UPDATE models SET active = 1 WHERE model_version = 'cola-2'").code(),
            absl::StatusCode::kAlreadyExists);
}

}  // namespace
}  // namespace concepttree::store
