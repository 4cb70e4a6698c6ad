// The store on a full disk and on a read-only database (issue 10): a write that cannot be
// kept fails with a status that says why and leaves nothing behind — no row, no frame file —
// while everything acknowledged before stays readable, the file passes integrity_check when
// reopened, and writes succeed again once there is room. The full disk is SQLite's
// max_page_count (DatabaseOptions::max_bytes), which fails exactly as a full disk does
// (SQLITE_FULL).
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include "absl/strings/str_cat.h"
#include "gmock/gmock.h"
#include "tests/store/store_fixture.h"

namespace concepttree::store::testing {
namespace {

using ::testing::HasSubstr;

int CountFiles(const std::string& dir) {
  int n = 0;
  std::error_code ec;
  for (auto it = std::filesystem::recursive_directory_iterator(dir, ec); !ec && it != std::filesystem::end(it);
       it.increment(ec))
    n += it->is_regular_file() ? 1 : 0;
  return n;
}

// Frames until the capped database refuses one; returns the ids acknowledged before it.
std::vector<int64_t> FillUntilFull(Store& store, absl::Status* refusal, const std::function<v1::Frame(int)>& frame) {
  std::vector<int64_t> stored;
  for (int i = 0; i < 5000; ++i) {
    auto put = store.PutFrame(frame(i));
    if (!put.ok()) {
      *refusal = put.status();
      return stored;
    }
    stored.push_back(put->frame_id());
  }
  return stored;
}

TEST_F(StoreFileTest, AFullDiskRefusesTheWriteAndKeepsEverythingBefore) {
  ASSERT_OK(store_->CreateEpisode(MakeEpisode("ep-1")));
  Reopen([](StoreOptions& o) { o.database.max_bytes = 256 << 10; });
  absl::Status refusal;
  const auto frame = [this](int i) {
    v1::Frame f = MakeFrame("ep-1", i, 0, 0);
    f.set_image(FakePng(std::string(2000, static_cast<char>('a' + i % 26)) + std::to_string(i)));
    return f;
  };
  const std::vector<int64_t> stored = FillUntilFull(*store_, &refusal, frame);
  ASSERT_FALSE(refusal.ok()) << "the cap never filled";
  ASSERT_GT(stored.size(), 10u);
  EXPECT_EQ(refusal.code(), absl::StatusCode::kResourceExhausted) << refusal;
  EXPECT_THAT(refusal.message(), HasSubstr("full"));

  // Nothing of the refused frame is left: every row and every file belongs to an acknowledged one.
  FrameQuery all{.episode_id = "ep-1"};
  int rows = 0;
  ASSERT_OK(store_->ListFrames(all, [&](const v1::Frame&) {
    ++rows;
    return absl::OkStatus();
  }));
  EXPECT_EQ(rows, static_cast<int>(stored.size()));
  EXPECT_EQ(CountFiles(db_path() + ".frames"), static_cast<int>(stored.size()));
  for (size_t i = 0; i < stored.size(); ++i) {
    auto back = store_->GetFrame(stored[i]);
    ASSERT_OK(back);
    EXPECT_EQ(back->image(), frame(static_cast<int>(i)).image());
  }
  // Reads go on while it is full; reopened, the file is sound (integrity_check)
  // and takes writes again once the cap is lifted.
  EXPECT_TRUE(store_->GetEpisode("ep-1").ok());
  Reopen();
  auto more = store_->PutFrame(frame(static_cast<int>(stored.size())));
  ASSERT_OK(more);
  EXPECT_EQ(CountFiles(db_path() + ".frames"), static_cast<int>(stored.size()) + 1);
}

TEST_F(StoreFileTest, AReadOnlyDatabaseRefusesWritesAndStillServesReads) {
  ASSERT_OK(store_->CreateEpisode(MakeEpisode("ep-1")));
  auto first = store_->PutFrame(MakeFrame("ep-1", 0, 0, 0));
  ASSERT_OK(first);
  Reopen([](StoreOptions& o) { o.database.read_only = true; });
  const absl::Status refused = store_->CreateEpisode(MakeEpisode("ep-2")).status();
  EXPECT_EQ(refused.code(), absl::StatusCode::kFailedPrecondition) << refused;
  EXPECT_THAT(refused.message(), HasSubstr("readonly"));
  const absl::Status frame_refused = store_->PutFrame(MakeFrame("ep-1", 1, 0, 1)).status();
  EXPECT_EQ(frame_refused.code(), absl::StatusCode::kFailedPrecondition) << frame_refused;
  EXPECT_EQ(CountFiles(db_path() + ".frames"), 1) << "the refused frame's file is removed again";
  auto back = store_->GetFrame(first->frame_id());
  ASSERT_OK(back);
  EXPECT_EQ(back->image(), MakeFrame("ep-1", 0, 0, 0).image());
  EXPECT_EQ(store_->GetEpisode("ep-2").status().code(), absl::StatusCode::kNotFound);
  Reopen();
  EXPECT_TRUE(store_->CreateEpisode(MakeEpisode("ep-2")).ok());
}

TEST(DatabaseOptions, ANegativeSizeCapIsRefused) {
  DatabaseOptions o;
  o.max_bytes = -1;
  const auto db = Database::Open(o);
  EXPECT_EQ(db.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(db.status().message(), HasSubstr("max_bytes"));
}

}  // namespace
}  // namespace concepttree::store::testing
