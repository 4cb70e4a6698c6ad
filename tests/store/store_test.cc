// Store tests across aggregates: durability on reopening, concurrency, and the one
// instantiation of the parameterised StoreTest suite (on ":memory:" and on a file) that
// every test file of tests/store/ shares (store_fixture.h).
#include <atomic>
#include <filesystem>
#include <fstream>
#include <thread>
#include <vector>

#include "common/store/store.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "tests/store/store_fixture.h"

namespace concepttree::store {
namespace {

using testing::StoreFileTest;
using testing::StoreTest;

TEST_F(StoreFileTest, DataSurvivesReopening) {
  AddModel("m1", true);
  ASSERT_OK(store_->CreateEpisode(MakeEpisode("ep-1")));
  const v1::Frame f = MakeFrame("ep-1", 0, 0, 0);
  const int64_t id = store_->PutFrame(f)->frame_id();
  ASSERT_OK(store_->PutDecision(MakeDecision("d1", 100, "open(fridge)")));
  Reopen();
  EXPECT_EQ(store_->GetFrame(id)->image(), f.image());
  EXPECT_EQ(store_->GetActiveModel("fruits-snacks")->info().model_version(), "m1");
  EXPECT_TRUE(store_->GetDecision("d1").ok());
}

// ctree store backup's library half: a consistent copy through SQLite's online backup API that
// opens as a store (the restore: put the copy in place of store.db) with everything in it.
TEST_F(StoreFileTest, BackupIsACompleteStoreThatPassesIntegrityCheck) {
  AddModel("m1", true);
  ASSERT_OK(store_->CreateEpisode(MakeEpisode("ep-1")));
  ASSERT_OK(store_->PutDecision(MakeDecision("d1", 100, "open(fridge)")));
  const std::string copy = dir_.file("backup.db");
  ASSERT_OK(store_->Backup(copy));
  EXPECT_FALSE(std::filesystem::exists(copy + ".tmp"));
  ASSERT_OK(store_->PutDecision(MakeDecision("d2", 101, "open(fridge)")));  // after the copy
  StoreOptions opt;
  opt.database.path = copy;
  auto restored = Store::Open(opt);
  ASSERT_TRUE(restored.ok()) << restored.status();
  EXPECT_EQ((*restored)->GetActiveModel("fruits-snacks")->info().model_version(), "m1");
  EXPECT_TRUE((*restored)->GetEpisode("ep-1").ok());
  EXPECT_TRUE((*restored)->GetDecision("d1").ok());
  EXPECT_EQ((*restored)->GetDecision("d2").status().code(), absl::StatusCode::kNotFound) << "a copy of one moment";
  EXPECT_EQ(store_->Backup("").code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(store_->Backup(dir_.file("no/such/dir/b.db")).code(), absl::StatusCode::kUnavailable);
}

// A damaged database file is refused at start with a message that says what to do.
TEST_F(StoreFileTest, ADamagedDatabaseIsRefusedAtOpen) {
  AddModel("m1", true);
  for (int i = 0; i < 200; ++i) ASSERT_OK(store_->PutDecision(MakeDecision("d" + std::to_string(i), 100 + i, "open(fridge)")));
  store_.reset();
  {
    // Zero a stretch in the middle of the file (its pages, not its header).
    std::fstream f(db_path(), std::ios::in | std::ios::out | std::ios::binary);
    f.seekg(0, std::ios::end);
    const std::streamoff size = f.tellg();
    ASSERT_GT(size, 16384);
    f.seekp(size / 2);
    const std::string zeros(4096, '\0');
    f.write(zeros.data(), static_cast<std::streamsize>(zeros.size()));
  }
  std::filesystem::remove(db_path() + "-wal");
  std::filesystem::remove(db_path() + "-shm");
  StoreOptions opt;
  opt.database.path = db_path();
  auto s = Store::Open(opt);
  ASSERT_FALSE(s.ok());
  EXPECT_THAT(std::string(s.status().message()), ::testing::AnyOf(::testing::HasSubstr("integrity_check"),
                                                                    ::testing::HasSubstr("malformed")));
  EXPECT_THAT(std::string(s.status().message()), ::testing::HasSubstr("store.db"));
}

TEST_P(StoreTest, ConcurrentWritersAndReadersAreSerialised) {
  AddModel("m1");
  constexpr int kThreads = 4;
  constexpr int kPerThread = 40;
  std::vector<std::thread> threads;
  std::atomic<int> failures{0};
  for (int t = 0; t < kThreads; ++t) {
    threads.emplace_back([&, t] {
      for (int i = 0; i < kPerThread; ++i) {
        if (!store_->PutDecision(MakeDecision(absl::StrCat("t", t, "-", i), 100 + i, "open(fridge)")).ok()) ++failures;
        if (!store_->Audit({.page_size = 7}, [](const store::AuditPage&) { return absl::OkStatus(); }).ok()) ++failures;
        if (!store_->GetDecision(absl::StrCat("t", t, "-", i)).ok()) ++failures;
      }
    });
  }
  for (auto& th : threads) th.join();
  EXPECT_EQ(failures.load(), 0);
  EXPECT_EQ(AuditAll({}).size(), static_cast<size_t>(kThreads * kPerThread));
}

// Runs on ":memory:" (images as BLOBs) and on a temporary file (images as content-addressed
// files beside it).
INSTANTIATE_TEST_SUITE_P(MemoryAndFile, StoreTest, ::testing::Values(false, true),
                         [](const ::testing::TestParamInfo<bool>& p) { return p.param ? "File" : "Memory"; });

}  // namespace
}  // namespace concepttree::store
