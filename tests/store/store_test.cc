// Store tests across aggregates: durability on reopening, concurrency, and the one
// instantiation of the parameterised StoreTest suite (on ":memory:" and on a file) that
// every test file of tests/store/ shares (store_fixture.h).
#include <atomic>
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
        v1::AuditRequest q;
        q.set_page_size(7);
        if (!store_->Audit(q, [](const v1::AuditPage&) { return absl::OkStatus(); }).ok()) ++failures;
        if (!store_->GetDecision(absl::StrCat("t", t, "-", i)).ok()) ++failures;
      }
    });
  }
  for (auto& th : threads) th.join();
  EXPECT_EQ(failures.load(), 0);
  v1::AuditRequest q;
  EXPECT_EQ(AuditAll(q).size(), static_cast<size_t>(kThreads * kPerThread));
}

// Runs on ":memory:" (images as BLOBs) and on a temporary file (images as content-addressed
// files beside it).
INSTANTIATE_TEST_SUITE_P(MemoryAndFile, StoreTest, ::testing::Values(false, true),
                         [](const ::testing::TestParamInfo<bool>& p) { return p.param ? "File" : "Memory"; });

}  // namespace
}  // namespace concepttree::store
