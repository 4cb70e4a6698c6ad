#include "common/store/database.h"

#include <fstream>

#include "common/util/status_macros.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "tests/store/store_test_util.h"

namespace concepttree::store {
namespace {

using ::testing::HasSubstr;

std::unique_ptr<Database> OpenMemory() {
  auto db = Database::Open({});
  EXPECT_TRUE(db.ok()) << db.status();
  return *std::move(db);
}

TEST(Database, TypedBindsRoundTrip) {
  auto db = OpenMemory();
  ASSERT_TRUE(db->Execute("CREATE TABLE t (i INTEGER, d REAL, s TEXT, b BLOB)").ok());
  const std::string blob("a\0b\xff", 4);
  {
    auto ins = db->Prepare("INSERT INTO t VALUES (?, ?, ?, ?)");
    ASSERT_TRUE(ins.ok()) << ins.status();
    ins->BindInt64(1, int64_t{1} << 62);
    ins->BindDouble(2, 0.1);
    ins->BindText(3, "move(mango, fridge)");
    ins->BindBlob(4, blob);
    ASSERT_TRUE(ins->Run().ok());
  }
  {
    auto ins = db->Prepare("INSERT INTO t VALUES (?, ?, ?, ?)");
    ASSERT_TRUE(ins.ok());
    ins->BindNull(1);
    ins->BindDouble(2, -2.5);
    ins->BindTextOrNull(3, "");
    ins->BindBlob(4, "");
    ASSERT_TRUE(ins->Run().ok());
  }
  auto q = db->Prepare("SELECT i, d, s, b, typeof(b), typeof(s) FROM t ORDER BY rowid");
  ASSERT_TRUE(q.ok());
  ASSERT_TRUE(*q->Step());
  EXPECT_EQ(q->ColumnInt64(0), int64_t{1} << 62);
  EXPECT_EQ(q->ColumnDouble(1), 0.1);
  EXPECT_EQ(q->ColumnText(2), "move(mango, fridge)");
  EXPECT_EQ(q->ColumnBlob(3), blob);
  ASSERT_TRUE(*q->Step());
  EXPECT_TRUE(q->ColumnIsNull(0));
  EXPECT_EQ(q->ColumnText(4), "blob");  // an empty blob stays a BLOB, not NULL
  EXPECT_EQ(q->ColumnText(5), "null");
  EXPECT_FALSE(*q->Step());
}

TEST(Database, StatementsAreCachedAndResetAfterUse) {
  auto db = OpenMemory();
  ASSERT_TRUE(db->Execute("CREATE TABLE t (x INTEGER)").ok());
  for (int i = 0; i < 5; ++i) {
    auto ins = db->Prepare("INSERT INTO t VALUES (?)");
    ASSERT_TRUE(ins.ok());
    ins->BindInt(1, i);
    ASSERT_TRUE(ins->Run().ok());
  }
  EXPECT_EQ(db->CachedStatementCount(), 1u);
  // A half-read query is reset when its handle goes away, so the next use starts over.
  for (int round = 0; round < 2; ++round) {
    auto q = db->Prepare("SELECT x FROM t ORDER BY x");
    ASSERT_TRUE(q.ok());
    ASSERT_TRUE(*q->Step());
    EXPECT_EQ(q->ColumnInt(0), 0);
  }
  // The same SQL while the cached statement is busy: a second, uncached statement.
  auto outer = db->Prepare("SELECT x FROM t ORDER BY x");
  ASSERT_TRUE(outer.ok());
  ASSERT_TRUE(*outer->Step());
  auto inner = db->Prepare("SELECT x FROM t ORDER BY x");
  ASSERT_TRUE(inner.ok());
  ASSERT_TRUE(*inner->Step());
  ASSERT_TRUE(*inner->Step());
  EXPECT_EQ(inner->ColumnInt(0), 1);
  ASSERT_TRUE(*outer->Step());
  EXPECT_EQ(outer->ColumnInt(0), 1);
  EXPECT_EQ(db->CachedStatementCount(), 2u);
}

TEST(Database, BadBindIndexIsReportedByStep) {
  auto db = OpenMemory();
  auto q = db->Prepare("SELECT ?");
  ASSERT_TRUE(q.ok());
  q->BindInt(7, 1);
  auto row = q->Step();
  ASSERT_FALSE(row.ok());
  EXPECT_THAT(row.status().message(), HasSubstr("bind #7"));
}

TEST(Database, TransactionRollsBackUnlessCommitted) {
  auto db = OpenMemory();
  ASSERT_TRUE(db->Execute("CREATE TABLE t (x INTEGER)").ok());
  {
    Transaction txn(db.get());
    ASSERT_TRUE(txn.Begin().ok());
    ASSERT_TRUE(db->Execute("INSERT INTO t VALUES (1)").ok());
    EXPECT_TRUE(db->InTransaction());
  }
  EXPECT_FALSE(db->InTransaction());
  {
    Transaction txn(db.get());
    ASSERT_TRUE(txn.Begin().ok());
    ASSERT_TRUE(db->Execute("INSERT INTO t VALUES (2)").ok());
    Transaction nested(db.get());
    EXPECT_EQ(nested.Begin().code(), absl::StatusCode::kFailedPrecondition);
    ASSERT_TRUE(txn.Commit().ok());
  }
  auto q = db->Prepare("SELECT group_concat(x) FROM t");
  ASSERT_TRUE(q.ok());
  ASSERT_TRUE(*q->Step());
  EXPECT_EQ(q->ColumnText(0), "2");
}

TEST(Database, ConstraintViolationsMapToActionableCodes) {
  auto db = OpenMemory();
  ASSERT_TRUE(db->Execute("CREATE TABLE parent (id INTEGER PRIMARY KEY);"
                          "CREATE TABLE child (id INTEGER PRIMARY KEY, parent INTEGER NOT NULL REFERENCES parent (id),"
                          " v INTEGER CHECK (v >= 0));"
                          "INSERT INTO parent VALUES (1);")
                  .ok());
  absl::Status fk = db->Execute("INSERT INTO child VALUES (1, 99, 0)");
  EXPECT_EQ(fk.code(), absl::StatusCode::kFailedPrecondition) << fk;
  EXPECT_THAT(fk.message(), HasSubstr("FOREIGN KEY"));
  EXPECT_THAT(fk.message(), HasSubstr("INSERT INTO child"));
  ASSERT_TRUE(db->Execute("INSERT INTO child VALUES (1, 1, 0)").ok());
  EXPECT_EQ(db->Execute("INSERT INTO child VALUES (1, 1, 0)").code(), absl::StatusCode::kAlreadyExists);
  EXPECT_EQ(db->Execute("INSERT INTO child VALUES (2, 1, -1)").code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_EQ(db->Execute("INSERT INTO child VALUES (3, NULL, 0)").code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_EQ(db->Execute("DELETE FROM parent").code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_FALSE(db->Prepare("SELEKT 1").ok());
}

TEST(Database, FileDatabaseUsesWalAndReportsBadPaths) {
  testing::TempDir dir;
  DatabaseOptions opt;
  opt.path = dir.file("a.db");
  opt.synchronous = DatabaseOptions::Synchronous::kFull;
  auto db = Database::Open(opt);
  ASSERT_TRUE(db.ok()) << db.status();
  auto q = (*db)->Prepare("PRAGMA journal_mode");
  ASSERT_TRUE(q.ok());
  ASSERT_TRUE(*q->Step());
  EXPECT_EQ(q->ColumnText(0), "wal");
  auto fk = (*db)->Prepare("PRAGMA foreign_keys");
  ASSERT_TRUE(fk.ok());
  ASSERT_TRUE(*fk->Step());
  EXPECT_EQ(fk->ColumnInt(0), 1);

  opt.path = dir.file("no/such/dir/a.db");
  auto missing = Database::Open(opt);
  ASSERT_FALSE(missing.ok());
  EXPECT_THAT(missing.status().message(), HasSubstr(opt.path));

  opt.path = dir.file("not_a_db.db");
  std::ofstream(opt.path) << "this is not an SQLite file, just some text that is long enough to have a header";
  auto junk = Database::Open(opt);
  ASSERT_FALSE(junk.ok());
  EXPECT_EQ(junk.status().code(), absl::StatusCode::kDataLoss) << junk.status();
  EXPECT_THAT(junk.status().message(), HasSubstr("not a usable SQLite database"));
}

// PRAGMA synchronous as the connection has it now: 1 NORMAL, 2 FULL.
int SynchronousLevel(Database& db) {
  auto q = db.Prepare("PRAGMA synchronous");
  EXPECT_TRUE(q.ok()) << q.status();
  if (!q.ok() || !*q->Step()) return -1;
  return q->ColumnInt(0);
}

TEST(Database, APowerLossTransactionCommitsAtFullWhateverTheDatabaseLevel) {
  testing::TempDir dir;
  DatabaseOptions opt;
  opt.path = dir.file("a.db");  // synchronous NORMAL, the default
  auto opened = Database::Open(opt);
  ASSERT_TRUE(opened.ok()) << opened.status();
  Database& db = **opened;
  ASSERT_TRUE(db.Execute("CREATE TABLE t (x INTEGER)").ok());
  EXPECT_EQ(SynchronousLevel(db), 1);
  {
    Transaction txn(&db, Durability::kPowerLoss);
    ASSERT_TRUE(txn.Begin().ok());
    EXPECT_EQ(SynchronousLevel(db), 2) << "the durable transaction's commit is at FULL";
    ASSERT_TRUE(db.Execute("INSERT INTO t VALUES (1)").ok());
    ASSERT_TRUE(txn.Commit().ok());
  }
  EXPECT_EQ(SynchronousLevel(db), 1) << "back to the database's level after the commit";
  EXPECT_EQ(db.full_sync_commits(), 1);
  {
    Transaction txn(&db);
    ASSERT_TRUE(txn.Begin().ok());
    EXPECT_EQ(SynchronousLevel(db), 1);
    ASSERT_TRUE(db.Execute("INSERT INTO t VALUES (2)").ok());
    ASSERT_TRUE(txn.Commit().ok());
  }
  {
    Transaction txn(&db, Durability::kPowerLoss);
    ASSERT_TRUE(txn.Begin().ok());
    ASSERT_TRUE(db.Execute("INSERT INTO t VALUES (3)").ok());
  }  // rolled back
  EXPECT_EQ(SynchronousLevel(db), 1) << "back to the database's level after a rollback";
  EXPECT_EQ(db.full_sync_commits(), 1) << "neither a NORMAL commit nor a rollback counts";

  opt.path = dir.file("b.db");
  opt.synchronous = DatabaseOptions::Synchronous::kFull;
  auto full = Database::Open(opt);
  ASSERT_TRUE(full.ok()) << full.status();
  ASSERT_TRUE((*full)->Execute("CREATE TABLE t (x INTEGER)").ok());
  Transaction txn(full->get());
  ASSERT_TRUE(txn.Begin().ok());
  ASSERT_TRUE(txn.Commit().ok());
  EXPECT_EQ(SynchronousLevel(**full), 2);
  EXPECT_EQ((*full)->full_sync_commits(), 1) << "a FULL database counts every commit";
}

}  // namespace
}  // namespace concepttree::store
