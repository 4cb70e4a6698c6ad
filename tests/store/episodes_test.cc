// Store tests: episodes and frames, image files, ListFrames and its FrameQuery
// (common/store/episodes.cc).
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "common/util/sha256.h"
#include "common/store/store.h"
#include "gmock/gmock.h"
#include "google/protobuf/util/message_differencer.h"
#include "gtest/gtest.h"
#include "tests/store/store_fixture.h"

namespace concepttree::store {
namespace {

using ::google::protobuf::util::MessageDifferencer;
using ::testing::ElementsAre;
using ::testing::HasSubstr;
using testing::FakePng;
using testing::StoreFileTest;
using testing::StoreTest;

// ----------------------------------------------------------------------------------------
// Episodes

TEST_P(StoreTest, EpisodesAreCreatedFetchedAndFiltered) {
  auto e = store_->CreateEpisode(MakeEpisode("ep-1"));
  ASSERT_OK(e);
  EXPECT_EQ(e->num_frames(), 0);
  EXPECT_EQ(e->seed(), uint64_t{1} << 63 | 7);
  EXPECT_GE(e->created().seconds(), 1700000000);  // the injected clock
  ASSERT_OK(store_->CreateEpisode(MakeEpisode("ep-2", "fruits-snacks", "test")));
  ASSERT_OK(store_->CreateEpisode(MakeEpisode("ep-3", "cola", "train")));

  auto got = store_->GetEpisode("ep-1");
  ASSERT_OK(got);
  EXPECT_TRUE(MessageDifferencer::Equals(*got, *e));
  ASSERT_EQ(got->steps_size(), 2);
  EXPECT_EQ(got->steps(1).skill(), "move(mango, fridge)");

  auto names = [](const std::vector<v1::Episode>& es) {
    std::vector<std::string> ids;
    for (const auto& x : es) ids.push_back(x.episode_id());
    return ids;
  };
  EXPECT_THAT(names(*store_->ListEpisodes("", "")), ElementsAre("ep-1", "ep-2", "ep-3"));
  EXPECT_THAT(names(*store_->ListEpisodes("fruits-snacks", "")), ElementsAre("ep-1", "ep-2"));
  EXPECT_THAT(names(*store_->ListEpisodes("", "train")), ElementsAre("ep-1", "ep-3"));
  EXPECT_THAT(names(*store_->ListEpisodes("fruits-snacks", "test")), ElementsAre("ep-2"));

  EXPECT_EQ(store_->CreateEpisode(MakeEpisode("ep-1")).status().code(), absl::StatusCode::kAlreadyExists);
  EXPECT_EQ(store_->GetEpisode("nope").status().code(), absl::StatusCode::kNotFound);
  v1::Episode bad = MakeEpisode("ep-4");
  bad.mutable_steps(1)->set_index(5);
  auto s = store_->CreateEpisode(bad);
  EXPECT_EQ(s.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(s.status().message(), HasSubstr("episode.steps[1].index"));
}

// ----------------------------------------------------------------------------------------
// Frames and image files

TEST_P(StoreTest, FramesRoundTripWithTheirImages) {
  ASSERT_OK(store_->CreateEpisode(MakeEpisode("ep-1")));
  const v1::Frame in = MakeFrame("ep-1", 0, 0, 0);
  auto put = store_->PutFrame(in);
  ASSERT_OK(put);
  EXPECT_GT(put->frame_id(), 0);
  EXPECT_TRUE(put->image().empty());

  auto got = store_->GetFrame(put->frame_id());
  ASSERT_OK(got);
  v1::Frame want = in;
  want.set_frame_id(put->frame_id());
  EXPECT_TRUE(MessageDifferencer::Equals(*got, want)) << got->DebugString();
  EXPECT_EQ(store_->GetEpisode("ep-1")->num_frames(), 1);

  const std::string sha = util::Sha256Hex(in.image());
  const std::filesystem::path file = std::filesystem::path(db_path() + ".frames") / sha.substr(0, 2) / (sha + ".png");
  EXPECT_EQ(std::filesystem::exists(file), on_file());
  EXPECT_EQ(store_->frames_dir().empty(), !on_file());

  // A frame outside any episode, raw RGB.
  v1::Frame raw;
  raw.set_robot_id("panda-2");
  raw.set_encoding(v1::IMAGE_ENCODING_RAW_RGB8);
  raw.set_width(2);
  raw.set_height(1);
  raw.set_image(std::string("\x01\x02\x03\x04\x05\x06", 6));
  auto raw_put = store_->PutFrame(raw);
  ASSERT_OK(raw_put);
  EXPECT_EQ(store_->GetFrame(raw_put->frame_id())->image(), raw.image());

  EXPECT_EQ(store_->GetFrame(12345).status().code(), absl::StatusCode::kNotFound);
  EXPECT_EQ(store_->GetFrame(0).status().code(), absl::StatusCode::kInvalidArgument);
}

TEST_F(StoreFileTest, IdenticalImagesShareOneFile) {
  ASSERT_OK(store_->CreateEpisode(MakeEpisode("ep-1")));
  v1::Frame a = MakeFrame("ep-1", 0, 0, 0);
  v1::Frame b = MakeFrame("ep-1", 1, 0, 1);
  b.set_image(a.image());
  ASSERT_OK(store_->PutFrame(a));
  ASSERT_OK(store_->PutFrame(b));
  int files = 0;
  for (const auto& entry : std::filesystem::recursive_directory_iterator(store_->frames_dir()))
    files += entry.is_regular_file();
  EXPECT_EQ(files, 1);
}

TEST_F(StoreFileTest, TamperedOrMissingImageFileIsDataLoss) {
  ASSERT_OK(store_->CreateEpisode(MakeEpisode("ep-1")));
  const v1::Frame f = MakeFrame("ep-1", 0, 0, 0);
  auto put = store_->PutFrame(f);
  ASSERT_OK(put);
  const std::string sha = util::Sha256Hex(f.image());
  const std::string file = store_->frames_dir() + "/" + sha.substr(0, 2) + "/" + sha + ".png";
  std::string tampered = f.image();
  tampered.back() ^= 1;
  std::ofstream(file, std::ios::binary | std::ios::trunc) << tampered;
  auto bad = store_->GetFrame(put->frame_id());
  EXPECT_EQ(bad.status().code(), absl::StatusCode::kDataLoss);
  EXPECT_THAT(bad.status().message(), HasSubstr("SHA-256"));
  std::filesystem::remove(file);
  auto gone = store_->GetFrame(put->frame_id());
  EXPECT_EQ(gone.status().code(), absl::StatusCode::kDataLoss);
  EXPECT_THAT(gone.status().message(), HasSubstr("missing"));
}

TEST_P(StoreTest, FrameValidationAndMissingEpisode) {
  v1::Frame f = MakeFrame("ep-missing", 0, 0, 0);
  auto orphan = store_->PutFrame(f);
  EXPECT_EQ(orphan.status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_THAT(orphan.status().message(), HasSubstr("frame.episode_id"));
  EXPECT_THAT(orphan.status().message(), HasSubstr("ep-missing"));
  if (on_file()) {  // nothing left behind by the failed write
    int files = 0;
    for (const auto& entry : std::filesystem::recursive_directory_iterator(store_->frames_dir()))
      files += entry.is_regular_file();
    EXPECT_EQ(files, 0);
  }

  f.set_episode_id("");
  f.set_encoding(v1::IMAGE_ENCODING_UNSPECIFIED);
  EXPECT_THAT(store_->PutFrame(f).status().message(), HasSubstr("frame.encoding"));
  f.set_encoding(v1::IMAGE_ENCODING_JPEG);
  EXPECT_THAT(store_->PutFrame(f).status().message(), HasSubstr("JPEG"));
  f.set_encoding(v1::IMAGE_ENCODING_RAW_RGB8);
  EXPECT_THAT(store_->PutFrame(f).status().message(), HasSubstr("RAW_RGB8"));
  f.clear_image();
  f.set_encoding(v1::IMAGE_ENCODING_PNG);
  EXPECT_EQ(store_->PutFrame(f).status().code(), absl::StatusCode::kInvalidArgument);
}

TEST_P(StoreTest, FramesOutsideAWindowKeepStepAndIndexUnset) {
  ASSERT_OK(store_->CreateEpisode(MakeEpisode("ep-1")));
  ASSERT_OK(store_->PutFrame(MakeFrame("ep-1", 0, 0, 0)));
  ASSERT_OK(store_->PutFrame(MakeFrame("ep-1", 1, -1, -1)));  // e.g. after the window
  FrameQuery req{.episode_id = "ep-1"};
  std::vector<v1::Frame> all;
  ASSERT_OK(store_->ListFrames(req, [&](const v1::Frame& f) {
    all.push_back(f);
    return absl::OkStatus();
  }));
  ASSERT_EQ(all.size(), 2u);
  EXPECT_TRUE(all[0].has_step() && all[0].has_window_index());
  EXPECT_EQ(all[0].window_index(), 0);
  EXPECT_FALSE(all[1].has_step()) << "an unset step must not come back as step 0";
  EXPECT_FALSE(all[1].has_window_index());
  req.decision_frames_only = true;
  int decision = 0;
  ASSERT_OK(store_->ListFrames(req, [&](const v1::Frame& f) {
    EXPECT_EQ(f.sequence(), 0);
    ++decision;
    return absl::OkStatus();
  }));
  EXPECT_EQ(decision, 1) << "a frame without a window index is not a decision frame";

  v1::Frame half = MakeFrame("ep-1", 2, 1, -1);
  EXPECT_THAT(store_->PutFrame(half).status().message(), HasSubstr("go together"));
  v1::Frame negative = MakeFrame("ep-1", 3, 0, 0);
  negative.set_step(-1);
  EXPECT_THAT(store_->PutFrame(negative).status().message(), HasSubstr("leave both unset"));
}

// ----------------------------------------------------------------------------------------
// ListFrames

TEST_P(StoreTest, ListFramesStreamsInOrderInBatches) {
  ASSERT_OK(store_->CreateEpisode(MakeEpisode("ep-1")));
  ASSERT_OK(store_->CreateEpisode(MakeEpisode("ep-2")));
  // 150 frames (more than one internal batch), inserted out of sequence order.
  for (int i = 149; i >= 0; --i) ASSERT_OK(store_->PutFrame(MakeFrame("ep-1", i, i / 50, i % 50)));
  ASSERT_OK(store_->PutFrame(MakeFrame("ep-2", 0, 0, 0)));

  FrameQuery req{.episode_id = "ep-1"};
  std::vector<int64_t> seqs;
  ASSERT_OK(store_->ListFrames(req, [&](const v1::Frame& f) {
    EXPECT_TRUE(f.image().empty());
    seqs.push_back(f.sequence());
    return absl::OkStatus();
  }));
  ASSERT_EQ(seqs.size(), 150u);
  for (int i = 0; i < 150; ++i) EXPECT_EQ(seqs[i], i);

  req.decision_frames_only = true;
  req.with_images = true;
  std::vector<int64_t> decision_seqs;
  ASSERT_OK(store_->ListFrames(req, [&](const v1::Frame& f) {
    EXPECT_EQ(f.image(), FakePng(absl::StrCat("frame-ep-1-", f.sequence())));
    decision_seqs.push_back(f.sequence());
    return absl::OkStatus();
  }));
  EXPECT_THAT(decision_seqs, ElementsAre(0, 50, 100));

  // The callback can stop the listing.
  int seen = 0;
  absl::Status stop = store_->ListFrames(req, [&](const v1::Frame&) {
    ++seen;
    return absl::CancelledError("enough");
  });
  EXPECT_EQ(stop.code(), absl::StatusCode::kCancelled);
  EXPECT_EQ(seen, 1);

  req.episode_id = "nope";
  EXPECT_EQ(store_->ListFrames(req, [](const v1::Frame&) { return absl::OkStatus(); }).code(),
            absl::StatusCode::kNotFound);
}

TEST_P(StoreTest, FrameQueryValidationNamesTheField) {
  ASSERT_OK(store_->CreateEpisode(MakeEpisode("ep-1")));
  ASSERT_OK(store_->PutFrame(MakeFrame("ep-1", 0, 0, 0)));
  int calls = 0;
  auto count = [&](const v1::Frame&) {
    ++calls;
    return absl::OkStatus();
  };
  const FrameQuery empty;
  EXPECT_FALSE(empty.with_images) << "metadata only unless asked";
  EXPECT_FALSE(empty.decision_frames_only);
  const absl::Status s = store_->ListFrames(empty, count);
  EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(s.message(), HasSubstr("list_frames.episode_id is empty"));
  EXPECT_EQ(ValidateFrameQuery(empty).code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(calls, 0);

  const FrameQuery ok{.episode_id = "ep-1"};
  ASSERT_OK(ValidateFrameQuery(ok));
  ASSERT_OK(store_->ListFrames(ok, count));
  EXPECT_EQ(calls, 1);
}

}  // namespace
}  // namespace concepttree::store
