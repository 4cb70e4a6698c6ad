#include "common/store/store.h"

#include <filesystem>
#include <fstream>
#include <thread>

#include "common/store/sha256.h"
#include "gmock/gmock.h"
#include "google/protobuf/util/message_differencer.h"
#include "gtest/gtest.h"
#include "tests/store/store_test_util.h"

namespace concepttree::store {
namespace {

using ::google::protobuf::util::MessageDifferencer;
using ::testing::ElementsAre;
using ::testing::HasSubstr;
using testing::FakePng;
using testing::SampleModel;
using testing::Step;
using testing::Ts;

#define ASSERT_OK(expr)                          \
  do {                                           \
    const auto& ct_s_ = (expr);                  \
    ASSERT_TRUE(ct_s_.ok()) << StatusOf(ct_s_);  \
  } while (0)

template <typename T>
absl::Status StatusOf(const absl::StatusOr<T>& s) {
  return s.status();
}
inline absl::Status StatusOf(const absl::Status& s) { return s; }

class StoreFixture : public ::testing::Test {
 protected:
  void SetUp() override { Reopen(); }

  virtual bool on_file() const = 0;
  std::string db_path() const { return dir_.file("store.db"); }

  void Reopen() {
    store_.reset();
    StoreOptions opt;
    if (on_file()) opt.database.path = db_path();
    opt.clock = [this] { return absl::FromUnixSeconds(1700000000) + absl::Seconds(tick_++); };
    auto s = Store::Open(opt);
    ASSERT_TRUE(s.ok()) << s.status();
    store_ = *std::move(s);
  }

  v1::Episode MakeEpisode(const std::string& id, const std::string& task = "fruits-snacks",
                          const std::string& split = "train") {
    v1::Episode e;
    e.set_episode_id(id);
    e.set_task(task);
    e.set_split(split);
    e.set_seed(uint64_t{1} << 63 | 7);  // above int64 max: stored bit for bit
    e.set_robot_id("panda-1");
    e.set_provenance("test");
    auto* s0 = e.add_steps();
    s0->set_index(0);
    s0->set_skill("open(fridge)");
    s0->set_num_frames(2);
    auto* s1 = e.add_steps();
    s1->set_index(1);
    s1->set_skill("move(mango, fridge)");
    s1->set_num_frames(2);
    return e;
  }

  v1::Frame MakeFrame(const std::string& episode, int64_t sequence, int step, int window_index) {
    v1::Frame f;
    f.set_episode_id(episode);
    f.set_robot_id("panda-1");
    f.set_camera_id("side");
    f.set_sequence(sequence);
    *f.mutable_capture_time() = Ts(1700000100 + sequence, 500);
    f.set_image(FakePng(absl::StrCat("frame-", episode, "-", sequence)));
    f.set_encoding(v1::IMAGE_ENCODING_PNG);
    f.set_width(256);
    f.set_height(256);
    f.mutable_crop()->set_x(280);
    f.mutable_crop()->set_side(720);
    f.mutable_crop()->set_output_size(256);
    if (step >= 0) f.set_step(step);  // -1: a frame outside any skill window
    if (window_index >= 0) f.set_window_index(window_index);
    return f;
  }

  // Registers model `version` of task fruits-snacks.
  void AddModel(const std::string& version, bool activate = false) {
    v1::ModelInfo info;
    info.set_model_version(version);
    ASSERT_OK(store_->PutModel(info, SampleModel(), activate));
  }

  v1::Decision MakeDecision(const std::string& id, int64_t t, const std::string& skill,
                            const std::string& expected = "") {
    v1::Decision d;
    d.set_decision_id(id);
    d.set_model_version("m1");
    d.set_robot_id("panda-1");
    d.set_step(0);
    d.mutable_concepts()->add_values(0.9);
    d.mutable_concepts()->add_names("door_open");
    d.mutable_concepts()->set_task("fruits-snacks");
    d.mutable_concepts()->set_concept_set_version(1);
    *d.mutable_previous_concepts() = d.concepts();
    *d.mutable_path()->add_steps() = Step(0, "door_open", 0.5, 0.9);
    d.mutable_path()->set_leaf(2);
    d.set_skill(skill);
    auto* p = d.add_leaf_distribution();
    p->set_skill(skill);
    p->set_probability(1.0);
    d.set_min_margin(0.4);
    *d.mutable_time() = Ts(t);
    d.set_expected_skill(expected);
    return d;
  }

  std::vector<v1::Decision> AuditAll(v1::AuditRequest q, std::vector<int>* page_sizes = nullptr) {
    std::vector<v1::Decision> out;
    int expect_page = 0;
    bool saw_last = false;
    absl::Status s = store_->Audit(q, [&](const v1::AuditPage& page) {
      EXPECT_FALSE(saw_last) << "a page after the last one";
      EXPECT_EQ(page.page(), expect_page++);
      saw_last = page.last();
      if (page_sizes) page_sizes->push_back(page.decisions_size());
      for (const auto& d : page.decisions()) out.push_back(d);
      return absl::OkStatus();
    });
    EXPECT_TRUE(s.ok()) << s;
    EXPECT_TRUE(saw_last);
    return out;
  }

  static std::vector<std::string> Ids(const std::vector<v1::Decision>& ds) {
    std::vector<std::string> ids;
    for (const auto& d : ds) ids.push_back(d.decision_id());
    return ids;
  }

  testing::TempDir dir_;
  int64_t tick_ = 0;
  std::unique_ptr<Store> store_;
};

// Runs on ":memory:" (images as BLOBs) and on a temporary file (images as content-addressed
// files beside it).
class StoreTest : public StoreFixture, public ::testing::WithParamInterface<bool> {
 protected:
  bool on_file() const override { return GetParam(); }
};

// File-only behaviour: image files, reopening.
class StoreFileTest : public StoreFixture {
 protected:
  bool on_file() const override { return true; }
};

INSTANTIATE_TEST_SUITE_P(MemoryAndFile, StoreTest, ::testing::Values(false, true),
                         [](const ::testing::TestParamInfo<bool>& p) { return p.param ? "File" : "Memory"; });

// ----------------------------------------------------------------------------------------
// Concept sets, skill libraries, tasks

v1::ConceptSet MakeConceptSet(const std::string& task, std::vector<std::string> names, int version = 0) {
  v1::ConceptSet s;
  s.set_task(task);
  s.set_version(version);
  for (const auto& n : names) {
    auto* c = s.add_concepts();
    c->set_name(n);
    c->set_description("is " + n + "?");
  }
  return s;
}

TEST_P(StoreTest, ConceptSetsAreVersionedListedAndFetched) {
  auto v1s = store_->PutConceptSet(MakeConceptSet("heat-bread", {"bread_inside_microwave", "microwave_door_open"}));
  ASSERT_OK(v1s);
  EXPECT_EQ(v1s->version(), 1);
  EXPECT_FALSE(v1s->frozen());
  auto v2s = store_->PutConceptSet(MakeConceptSet("heat-bread", {"bread_inside_microwave", "switch_on"}));
  ASSERT_OK(v2s);
  EXPECT_EQ(v2s->version(), 2);

  auto latest = store_->GetConceptSet("heat-bread", 0);
  ASSERT_OK(latest);
  EXPECT_EQ(latest->version(), 2);
  EXPECT_EQ(latest->concepts(1).name(), "switch_on");
  EXPECT_EQ(latest->concepts(1).description(), "is switch_on?");
  auto first = store_->GetConceptSet("heat-bread", 1);
  ASSERT_OK(first);
  EXPECT_TRUE(MessageDifferencer::Equals(*first, *v1s));

  auto all = store_->ListConceptSets("heat-bread");
  ASSERT_OK(all);
  ASSERT_EQ(all->size(), 2u);
  EXPECT_EQ((*all)[0].version(), 1);
  EXPECT_EQ((*all)[1].version(), 2);
  EXPECT_TRUE(store_->ListConceptSets("cola")->empty());

  EXPECT_EQ(store_->GetConceptSet("heat-bread", 3).status().code(), absl::StatusCode::kNotFound);
  EXPECT_EQ(store_->GetConceptSet("cola", 0).status().code(), absl::StatusCode::kNotFound);

  // An unfrozen version can be replaced in place.
  auto replaced = store_->PutConceptSet(MakeConceptSet("heat-bread", {"a_b", "c_d", "e_f"}, 2));
  ASSERT_OK(replaced);
  EXPECT_EQ(replaced->concepts_size(), 3);
  // An explicit new version number is created as given.
  auto v7 = store_->PutConceptSet(MakeConceptSet("heat-bread", {"x_y"}, 7));
  ASSERT_OK(v7);
  EXPECT_EQ(store_->GetConceptSet("heat-bread", 0)->version(), 7);
}

TEST_P(StoreTest, FrozenConceptSetIsImmutable) {
  ASSERT_OK(store_->PutConceptSet(MakeConceptSet("cola", {"cola_in_hand", "fridge_door_open"})));
  auto frozen = store_->FreezeConceptSet("cola", 1);
  ASSERT_OK(frozen);
  EXPECT_TRUE(frozen->frozen());
  ASSERT_OK(store_->FreezeConceptSet("cola", 0));  // idempotent

  auto edit = store_->PutConceptSet(MakeConceptSet("cola", {"cola_in_hand"}, 1));
  EXPECT_EQ(edit.status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_THAT(edit.status().message(), HasSubstr("frozen"));
  EXPECT_THAT(edit.status().message(), HasSubstr("new version"));
  EXPECT_EQ(store_->GetConceptSet("cola", 1)->concepts_size(), 2);

  // Retrying the identical frozen set is not a change.
  v1::ConceptSet same = MakeConceptSet("cola", {"cola_in_hand", "fridge_door_open"}, 1);
  same.set_frozen(true);
  ASSERT_OK(store_->PutConceptSet(same));

  // Edits go to a new version; a set can be frozen as it is stored.
  v1::ConceptSet next = MakeConceptSet("cola", {"cola_in_hand"});
  next.set_frozen(true);
  auto v2 = store_->PutConceptSet(next);
  ASSERT_OK(v2);
  EXPECT_EQ(v2->version(), 2);
  EXPECT_TRUE(v2->frozen());
}

TEST_P(StoreTest, ConceptSetValidationNamesTheField) {
  EXPECT_THAT(store_->PutConceptSet(MakeConceptSet("", {"a"})).status().message(), HasSubstr("concept_set.task"));
  auto dup = store_->PutConceptSet(MakeConceptSet("cola", {"a", "a"}));
  EXPECT_EQ(dup.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(dup.status().message(), HasSubstr("concept_set.concepts[1].name"));
  EXPECT_EQ(store_->PutConceptSet(MakeConceptSet("cola", {})).status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(store_->FreezeConceptSet("cola", 1).status().code(), absl::StatusCode::kNotFound);
}

TEST_P(StoreTest, SkillLibraryIsReplacedWholeAndTasksAreListed) {
  v1::SkillLibrary lib;
  lib.set_task("fruits-snacks");
  for (const char* n : {"open(fridge)", "move(mango, fridge)", "close(fridge)"}) {
    auto* s = lib.add_skills();
    s->set_name(n);
  }
  lib.mutable_skills(1)->set_verb("move");
  lib.mutable_skills(1)->add_args("mango");
  lib.mutable_skills(1)->add_args("fridge");
  lib.add_expert_sequence("open(fridge)");
  lib.add_expert_sequence("move(mango, fridge)");
  ASSERT_OK(store_->PutSkillLibrary(lib));
  auto got = store_->GetSkillLibrary("fruits-snacks");
  ASSERT_OK(got);
  EXPECT_TRUE(MessageDifferencer::Equals(*got, lib));

  lib.add_expert_sequence("close(fridge)");
  ASSERT_OK(store_->PutSkillLibrary(lib));
  EXPECT_EQ(store_->GetSkillLibrary("fruits-snacks")->expert_sequence_size(), 3);

  lib.add_expert_sequence("pour(pot, cup)");
  auto bad = store_->PutSkillLibrary(lib);
  EXPECT_EQ(bad.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(bad.status().message(), HasSubstr("expert_sequence[3]"));
  EXPECT_EQ(store_->GetSkillLibrary("coffee").status().code(), absl::StatusCode::kNotFound);

  ASSERT_OK(store_->PutConceptSet(MakeConceptSet("cola", {"a_b"})));
  EXPECT_THAT(*store_->ListTasks(), ElementsAre("cola", "fruits-snacks"));
}

// ----------------------------------------------------------------------------------------
// Episodes and frames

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

  const std::string sha = Sha256Hex(in.image());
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
  const std::string sha = Sha256Hex(f.image());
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

TEST_P(StoreTest, ListFramesStreamsInOrderInBatches) {
  ASSERT_OK(store_->CreateEpisode(MakeEpisode("ep-1")));
  ASSERT_OK(store_->CreateEpisode(MakeEpisode("ep-2")));
  // 150 frames (more than one internal batch), inserted out of sequence order.
  for (int i = 149; i >= 0; --i) ASSERT_OK(store_->PutFrame(MakeFrame("ep-1", i, i / 50, i % 50)));
  ASSERT_OK(store_->PutFrame(MakeFrame("ep-2", 0, 0, 0)));

  v1::ListFramesRequest req;
  req.set_episode_id("ep-1");
  std::vector<int64_t> seqs;
  ASSERT_OK(store_->ListFrames(req, [&](const v1::Frame& f) {
    EXPECT_TRUE(f.image().empty());
    seqs.push_back(f.sequence());
    return absl::OkStatus();
  }));
  ASSERT_EQ(seqs.size(), 150u);
  for (int i = 0; i < 150; ++i) EXPECT_EQ(seqs[i], i);

  req.set_decision_frames_only(true);
  req.set_with_images(true);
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

  req.set_episode_id("nope");
  EXPECT_EQ(store_->ListFrames(req, [](const v1::Frame&) { return absl::OkStatus(); }).code(),
            absl::StatusCode::kNotFound);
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
  v1::ListFramesRequest req;
  req.set_episode_id("ep-1");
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
  req.set_decision_frames_only(true);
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
// Labels and features

TEST_P(StoreTest, LabelsAreStoredReplacedAndListed) {
  ASSERT_OK(store_->CreateEpisode(MakeEpisode("ep-1")));
  ASSERT_OK(store_->CreateEpisode(MakeEpisode("ep-2")));
  const int64_t f0 = store_->PutFrame(MakeFrame("ep-1", 0, 0, 0))->frame_id();
  const int64_t f1 = store_->PutFrame(MakeFrame("ep-1", 1, 0, 1))->frame_id();
  const int64_t other = store_->PutFrame(MakeFrame("ep-2", 0, 0, 0))->frame_id();

  v1::PutLabelsRequest req;
  auto add = [&](int64_t frame, const std::string& concept_name, int value, const std::string& annotator) {
    v1::Label* l = req.add_labels();
    l->set_frame_id(frame);
    l->set_concept_name(concept_name);
    l->set_value(value);
    l->set_annotator(annotator);
    l->set_model("gpt-x");
    l->set_prompt_version("a2");
    l->set_raw_reply("{\"door_open\": 1}");
    l->set_copied_from_window_start(frame == f1);
  };
  add(f1, "door_open", 1, "sim-vlm");
  add(f0, "mango_in_hand", 0, "sim-vlm");
  add(f0, "door_open", 1, "sim-vlm");
  add(f0, "door_open", 0, "human");
  add(other, "door_open", 1, "sim-vlm");
  auto n = store_->PutLabels(req);
  ASSERT_OK(n);
  EXPECT_EQ(*n, 5);

  auto all = store_->ListLabels("ep-1", "");
  ASSERT_OK(all);
  ASSERT_EQ(all->size(), 4u);
  EXPECT_EQ((*all)[0].frame_id(), f0);
  EXPECT_EQ((*all)[0].concept_name(), "door_open");
  EXPECT_EQ((*all)[0].annotator(), "human");
  EXPECT_EQ((*all)[2].concept_name(), "mango_in_hand");
  EXPECT_EQ((*all)[3].frame_id(), f1);
  EXPECT_TRUE((*all)[3].copied_from_window_start());
  EXPECT_EQ((*all)[3].raw_reply(), "{\"door_open\": 1}");
  EXPECT_EQ(store_->ListLabels("ep-1", "human")->size(), 1u);

  // Same key again replaces the value.
  v1::PutLabelsRequest again;
  *again.add_labels() = (*all)[0];
  again.mutable_labels(0)->set_value(1);
  ASSERT_OK(store_->PutLabels(again));
  auto human = store_->ListLabels("ep-1", "human");
  ASSERT_EQ(human->size(), 1u);
  EXPECT_EQ((*human)[0].value(), 1);

  v1::PutLabelsRequest bad;
  *bad.add_labels() = (*all)[0];
  *bad.add_labels() = (*all)[0];
  bad.mutable_labels(1)->set_value(2);
  auto s = store_->PutLabels(bad);
  EXPECT_EQ(s.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(s.status().message(), HasSubstr("labels[1].value"));
  bad.mutable_labels(1)->set_value(0);
  bad.mutable_labels(1)->set_frame_id(999);
  s = store_->PutLabels(bad);
  EXPECT_EQ(s.status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_THAT(s.status().message(), HasSubstr("frame 999"));
  // All or nothing: the valid first label of the failed batch was not applied either.
  EXPECT_EQ((*store_->ListLabels("ep-1", "human"))[0].value(), 1);
  EXPECT_EQ(store_->ListLabels("nope", "").status().code(), absl::StatusCode::kNotFound);
}

TEST_P(StoreTest, FeatureCacheHitsAndMisses) {
  ASSERT_OK(store_->CreateEpisode(MakeEpisode("ep-1")));
  const int64_t f0 = store_->PutFrame(MakeFrame("ep-1", 0, 0, 0))->frame_id();
  const int64_t f1 = store_->PutFrame(MakeFrame("ep-1", 1, 0, 1))->frame_id();
  v1::PutFeaturesRequest put;
  put.set_encoder_id("classic");
  put.set_encoder_version("1");
  auto* ff = put.add_features();
  ff->set_frame_id(f0);
  for (float v : {0.5f, -1.25f, 3.0e-8f}) ff->add_values(v);
  auto n = store_->PutFeatures(put);
  ASSERT_OK(n);
  EXPECT_EQ(*n, 1);

  v1::GetFeaturesRequest get;
  get.set_encoder_id("classic");
  get.set_encoder_version("1");
  get.add_frame_ids(f1);
  get.add_frame_ids(f0);
  auto got = store_->GetFeatures(get);
  ASSERT_OK(got);
  ASSERT_EQ(got->features_size(), 1);
  EXPECT_TRUE(MessageDifferencer::Equals(got->features(0), *ff));
  EXPECT_THAT(got->missing_frame_ids(), ElementsAre(f1));
  get.set_encoder_version("2");
  EXPECT_EQ(store_->GetFeatures(get)->missing_frame_ids_size(), 2);

  // Same encoder version, different dimension: refused.
  ff->add_values(1.0f);
  ff->set_frame_id(f1);
  auto dim = store_->PutFeatures(put);
  EXPECT_EQ(dim.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(dim.status().message(), HasSubstr("dimension 3"));
  ff->set_frame_id(777);
  put.set_encoder_version("2");
  EXPECT_EQ(store_->PutFeatures(put).status().code(), absl::StatusCode::kFailedPrecondition);
  put.set_encoder_id("");
  EXPECT_THAT(store_->PutFeatures(put).status().message(), HasSubstr("encoder_id"));
}

// ----------------------------------------------------------------------------------------
// Models

TEST_P(StoreTest, ModelsAreRegisteredWithInfoDerivedFromTheFile) {
  auto info = store_->PutModel(v1::ModelInfo(), SampleModel(), false);
  ASSERT_OK(info);
  EXPECT_EQ(info->model_version(), "fruits-snacks-1");
  EXPECT_EQ(info->task(), "fruits-snacks");
  EXPECT_TRUE(info->history());
  EXPECT_EQ(info->encoder_id(), "classic");
  EXPECT_EQ(info->num_concepts(), 1);
  EXPECT_GT(info->num_nodes(), 1);
  EXPECT_EQ(info->metrics().at("val_step_accuracy"), 0.75);
  EXPECT_FALSE(info->active());

  auto got = store_->GetModel("fruits-snacks-1");
  ASSERT_OK(got);
  EXPECT_TRUE(MessageDifferencer::Equals(got->info(), *info));
  v1::ModelFile want = SampleModel();
  want.set_model_version("fruits-snacks-1");
  EXPECT_TRUE(MessageDifferencer::Equals(got->model(), want));

  v1::ModelInfo named;
  named.set_model_version("fs-special");
  named.set_job_id("job-9");
  (*named.mutable_metrics())["cr"] = 0.9;
  ASSERT_OK(store_->PutModel(named, SampleModel(), false));
  auto second = store_->PutModel(v1::ModelInfo(), SampleModel(), false);
  ASSERT_OK(second);
  EXPECT_EQ(second->model_version(), "fruits-snacks-3");

  auto list = store_->ListModels("fruits-snacks");
  ASSERT_OK(list);
  ASSERT_EQ(list->size(), 3u);
  EXPECT_EQ((*list)[0].model_version(), "fruits-snacks-3");  // newest first
  EXPECT_EQ((*list)[1].model_version(), "fs-special");
  EXPECT_EQ((*list)[1].job_id(), "job-9");
  EXPECT_EQ((*list)[1].metrics().at("cr"), 0.9);
  EXPECT_TRUE(store_->ListModels("cola")->empty());
  EXPECT_EQ(store_->ListModels("")->size(), 3u);

  EXPECT_EQ(store_->PutModel(named, SampleModel(), false).status().code(), absl::StatusCode::kAlreadyExists);
  EXPECT_EQ(store_->GetModel("nope").status().code(), absl::StatusCode::kNotFound);
  v1::ModelFile broken = SampleModel();
  broken.mutable_tree()->mutable_children_left()->RemoveLast();
  auto b = store_->PutModel(v1::ModelInfo(), broken, false);
  EXPECT_EQ(b.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(b.status().message(), HasSubstr("model:"));
  v1::ModelInfo wrong_task;
  wrong_task.set_task("cola");
  EXPECT_EQ(store_->PutModel(wrong_task, SampleModel(), false).status().code(), absl::StatusCode::kInvalidArgument);
}

TEST_P(StoreTest, ExactlyOneActiveModelPerTask) {
  EXPECT_EQ(store_->GetActiveModel("fruits-snacks").status().code(), absl::StatusCode::kNotFound);
  AddModel("a", /*activate=*/true);
  AddModel("b");
  ASSERT_OK(store_->PutModel(v1::ModelInfo(), SampleModel("cola"), true));
  EXPECT_EQ(store_->GetActiveModel("fruits-snacks")->info().model_version(), "a");

  auto count_active = [&](const std::string& task) {
    int n = 0;
    const auto models = store_->ListModels(task);
    EXPECT_TRUE(models.ok());
    for (const auto& m : *models) n += m.active();
    return n;
  };
  auto act = store_->ActivateModel("b");
  ASSERT_OK(act);
  EXPECT_TRUE(act->active());
  EXPECT_EQ(count_active("fruits-snacks"), 1);
  EXPECT_EQ(store_->GetActiveModel("fruits-snacks")->info().model_version(), "b");
  EXPECT_EQ(store_->GetActiveModel("cola")->info().model_version(), "cola-1");  // other task untouched
  ASSERT_OK(store_->ActivateModel("b"));  // idempotent
  EXPECT_EQ(count_active("fruits-snacks"), 1);
  AddModel("c", /*activate=*/true);
  EXPECT_EQ(count_active("fruits-snacks"), 1);
  EXPECT_EQ(store_->GetActiveModel("fruits-snacks")->info().model_version(), "c");
  EXPECT_EQ(store_->ActivateModel("zzz").status().code(), absl::StatusCode::kNotFound);
  EXPECT_EQ(store_->GetActiveModel("fruits-snacks")->model().model_version(), "c");
}

// ----------------------------------------------------------------------------------------
// Decisions, audit, interventions, overrides

TEST_P(StoreTest, DecisionsRoundTripEveryField) {
  AddModel("m1");
  ASSERT_OK(store_->CreateEpisode(MakeEpisode("ep-1")));
  const int64_t frame = store_->PutFrame(MakeFrame("ep-1", 0, 0, 0))->frame_id();
  v1::Decision d = MakeDecision("d-1", 1700000500, "open(fridge)", "open(fridge)");
  d.set_episode_id("ep-1");
  d.set_frame_id(frame);
  *d.mutable_path()->add_steps() = Step(3, "mango_in_fridge", 0.25, 0.1, v1::CONCEPT_COPY_HISTORY);
  d.mutable_time()->set_nanos(123456789);
  auto* p2 = d.add_leaf_distribution();
  p2->set_skill("close(fridge)");
  p2->set_probability(0.25);
  auto put = store_->PutDecision(d);
  ASSERT_OK(put);
  EXPECT_TRUE(MessageDifferencer::Equals(*put, d));
  auto got = store_->GetDecision("d-1");
  ASSERT_OK(got);
  EXPECT_TRUE(MessageDifferencer::Equals(*got, d)) << got->DebugString();

  // Id and time assigned when absent.
  v1::Decision anon = MakeDecision("", 0, "close(fridge)");
  anon.clear_time();
  auto a = store_->PutDecision(anon);
  ASSERT_OK(a);
  EXPECT_THAT(a->decision_id(), ::testing::MatchesRegex("[0-9a-f]{8}-[0-9a-f]{4}-4[0-9a-f]{3}-[89ab][0-9a-f]{3}-[0-9a-f]{12}"));
  EXPECT_GE(a->time().seconds(), 1700000000);
  EXPECT_TRUE(store_->GetDecision(a->decision_id()).ok());

  EXPECT_EQ(store_->PutDecision(d).status().code(), absl::StatusCode::kAlreadyExists);
  EXPECT_EQ(store_->GetDecision("nope").status().code(), absl::StatusCode::kNotFound);
}

TEST_P(StoreTest, DecisionForeignKeysAreCheckedWithClearErrors) {
  v1::Decision d = MakeDecision("d-1", 1700000500, "open(fridge)");
  auto no_model = store_->PutDecision(d);
  EXPECT_EQ(no_model.status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_THAT(no_model.status().message(), HasSubstr("model 'm1' is not registered"));
  AddModel("m1");
  d.set_frame_id(42);
  auto no_frame = store_->PutDecision(d);
  EXPECT_EQ(no_frame.status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_THAT(no_frame.status().message(), HasSubstr("frame 42"));
  d.set_frame_id(0);
  d.mutable_path()->mutable_steps(0)->clear_concept_name();
  EXPECT_THAT(store_->PutDecision(d).status().message(), HasSubstr("decision.path.steps[0].concept_name"));
  d.clear_path();
  d.clear_skill();
  EXPECT_EQ(store_->PutDecision(d).status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(store_->GetDecision("d-1").status().code(), absl::StatusCode::kNotFound);
}

// A decision's episode is the run the policy decided in: live runs need not be stored.
TEST_P(StoreTest, DecisionsOfALiveRunNeedNoStoredEpisode) {
  AddModel("m1");
  v1::Decision d = MakeDecision("d-1", 1700000500, "open(fridge)");
  d.set_episode_id("live-run-7");
  ASSERT_OK(store_->PutDecision(d));
  v1::AuditRequest q;
  q.set_episode_id("live-run-7");
  EXPECT_THAT(Ids(AuditAll(q)), ElementsAre("d-1"));
  EXPECT_EQ(store_->GetDecision("d-1")->episode_id(), "live-run-7");
}

TEST_P(StoreTest, InterventionsAndOverridesAreLinkedToTheirDecision) {
  AddModel("m1");
  ASSERT_OK(store_->PutDecision(MakeDecision("d-1", 1700000500, "open(fridge)")));
  EXPECT_FALSE(store_->GetDecision("d-1")->intervened());

  v1::Intervention iv;
  iv.set_decision_id("d-1");
  auto* e = iv.add_edits();
  e->set_concept_name("door_open");
  e->set_value(0.0);
  *iv.mutable_new_path()->add_steps() = Step(0, "door_open", 0.5, 0.0);
  iv.mutable_new_path()->set_leaf(1);
  iv.set_new_skill("close(fridge)");
  iv.set_operator_id("alice");
  auto put = store_->PutIntervention(iv);
  ASSERT_OK(put);
  EXPECT_FALSE(put->intervention_id().empty());
  EXPECT_EQ(put->edits(0).copy(), v1::CONCEPT_COPY_CURRENT);  // the default copy
  v1::Intervention second = iv;
  second.set_intervention_id("iv-2");
  second.mutable_edits(0)->set_copy(v1::CONCEPT_COPY_HISTORY);
  ASSERT_OK(store_->PutIntervention(second));
  EXPECT_TRUE(store_->GetDecision("d-1")->intervened());

  auto list = store_->ListInterventions("d-1");
  ASSERT_OK(list);
  ASSERT_EQ(list->size(), 2u);
  EXPECT_TRUE(MessageDifferencer::Equals((*list)[0], *put));
  EXPECT_EQ((*list)[1].intervention_id(), "iv-2");
  EXPECT_EQ((*list)[1].edits(0).copy(), v1::CONCEPT_COPY_HISTORY);

  v1::Override ov;
  ov.set_decision_id("d-1");
  ov.set_skill("close(fridge)");
  ov.set_reason("door already open");
  ov.set_operator_id("bob");
  auto ovp = store_->PutOverride(ov);
  ASSERT_OK(ovp);
  auto ovs = store_->ListOverrides("d-1");
  ASSERT_OK(ovs);
  ASSERT_EQ(ovs->size(), 1u);
  EXPECT_TRUE(MessageDifferencer::Equals((*ovs)[0], *ovp));

  iv.set_decision_id("d-404");
  auto orphan = store_->PutIntervention(iv);
  EXPECT_EQ(orphan.status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_THAT(orphan.status().message(), HasSubstr("intervention.decision_id: decision 'd-404' does not exist"));
  ov.set_decision_id("d-404");
  EXPECT_EQ(store_->PutOverride(ov).status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_EQ(store_->ListInterventions("d-404").status().code(), absl::StatusCode::kNotFound);
  EXPECT_EQ(store_->PutIntervention(second).status().code(), absl::StatusCode::kAlreadyExists);
  iv.set_decision_id("d-1");
  iv.clear_edits();
  EXPECT_THAT(store_->PutIntervention(iv).status().message(), HasSubstr("intervention.edits is empty"));
}

TEST_P(StoreTest, CommandsAreStoredWithTheirDecisionAndNeverChangeOnceEnded) {
  AddModel("m1");
  ASSERT_OK(store_->PutDecision(MakeDecision("d-1", 1700000500, "open(fridge)")));
  v1::CommandResult c;
  c.set_command_id("c-1");
  c.set_decision_id("d-1");
  c.set_episode_id("ep-live");
  c.set_robot_id("panda-1");
  c.set_step(0);
  c.set_sequence(1);
  c.set_skill("open(fridge)");
  c.set_state(v1::COMMAND_STATE_EXECUTING);
  c.set_progress(0.4);
  c.mutable_sent()->set_seconds(1700000501);
  ASSERT_OK(store_->PutCommand(c));
  c.set_state(v1::COMMAND_STATE_SUCCEEDED);
  c.set_progress(1.0);
  c.set_at_observation_pose(true);
  c.mutable_ended()->set_seconds(1700000509);
  ASSERT_OK(store_->PutCommand(c));
  ASSERT_OK(store_->PutCommand(c));  // the same final state again: a no-op

  // A record-mode command has no decision; a rejected one keeps its reason.
  v1::CommandResult rec = c;
  rec.set_command_id("c-2");
  rec.clear_decision_id();
  rec.set_step(1);
  rec.set_sequence(2);
  rec.set_skill("close(fridge)");
  rec.set_state(v1::COMMAND_STATE_REJECTED);
  rec.set_reason("decision frame is 3000 ms old (limit 2000 ms); not sent");
  ASSERT_OK(store_->PutCommand(rec));

  auto by_episode = store_->ListCommands("ep-live", "");
  ASSERT_OK(by_episode);
  ASSERT_EQ(by_episode->size(), 2u);
  EXPECT_TRUE(MessageDifferencer::Equals((*by_episode)[0], c)) << (*by_episode)[0].DebugString();
  EXPECT_TRUE(MessageDifferencer::Equals((*by_episode)[1], rec)) << (*by_episode)[1].DebugString();
  auto by_decision = store_->ListCommands("", "d-1");
  ASSERT_OK(by_decision);
  ASSERT_EQ(by_decision->size(), 1u);
  EXPECT_EQ((*by_decision)[0].command_id(), "c-1");

  // Ended commands never change; the row is untouched by the refused write.
  v1::CommandResult late = c;
  late.set_state(v1::COMMAND_STATE_CANCELED);
  auto refused = store_->PutCommand(late);
  EXPECT_EQ(refused.status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_THAT(refused.status().message(), HasSubstr("already ended as COMMAND_STATE_SUCCEEDED"));
  late = c;
  late.set_skill("close(fridge)");
  late.set_state(v1::COMMAND_STATE_SUCCEEDED);
  EXPECT_THAT(store_->PutCommand(late).status().message(), HasSubstr("skill and decision never change"));
  EXPECT_EQ((*store_->ListCommands("ep-live", ""))[0].state(), v1::COMMAND_STATE_SUCCEEDED);

  // Bad input names the problem.
  v1::CommandResult bad = c;
  bad.set_command_id("c-3");
  bad.set_decision_id("d-404");
  EXPECT_THAT(store_->PutCommand(bad).status().message(), HasSubstr("command.decision_id: decision 'd-404' does not exist"));
  bad.clear_decision_id();
  bad.clear_skill();
  EXPECT_THAT(store_->PutCommand(bad).status().message(), HasSubstr("command.skill is empty"));
  bad.set_skill("x");
  bad.set_state(v1::COMMAND_STATE_UNSPECIFIED);
  EXPECT_THAT(store_->PutCommand(bad).status().message(), HasSubstr("state is not set"));
  bad.set_state(v1::COMMAND_STATE_SENT);
  bad.set_progress(1.5);
  EXPECT_THAT(store_->PutCommand(bad).status().message(), HasSubstr("outside [0, 1]"));
  EXPECT_EQ(store_->ListCommands("", "").status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(store_->ListCommands("ep-live", "d-1").status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_TRUE(store_->ListCommands("ep-none", "")->empty());
}

TEST_P(StoreTest, EpisodeReportsRoundTripAndOnlyFinalOnesAreStored) {
  ASSERT_OK(store_->CreateEpisode(MakeEpisode("ep-r")));
  EXPECT_EQ(store_->GetEpisodeReport("ep-r").status().code(), absl::StatusCode::kNotFound);
  v1::EpisodeReport r;
  r.set_episode_id("ep-r");
  r.set_task("heat-bread");
  r.set_mode(v1::EPISODE_MODE_EVALUATION);
  r.set_robot_id("panda-1");
  r.set_running(true);
  auto* st = r.add_steps();
  st->set_step(0);
  st->set_predicted_skill("open(microwave)");
  st->set_expected_skill("open(microwave)");
  st->set_executed_skill("open(microwave)");
  st->set_command_state(v1::COMMAND_STATE_SUCCEEDED);
  auto running = store_->PutEpisodeReport(r);
  EXPECT_EQ(running.status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_THAT(running.status().message(), HasSubstr("still running"));
  r.set_running(false);
  r.set_completed(false);
  r.set_completion_rate(1.0 / 7);
  r.set_end_reason("step limit (1) reached");
  ASSERT_OK(store_->PutEpisodeReport(r));
  auto back = store_->GetEpisodeReport("ep-r");
  ASSERT_OK(back);
  EXPECT_TRUE(MessageDifferencer::Equals(*back, r));
  r.set_end_reason("replaced");
  ASSERT_OK(store_->PutEpisodeReport(r));
  EXPECT_EQ(store_->GetEpisodeReport("ep-r")->end_reason(), "replaced");

  v1::EpisodeReport orphan = r;
  orphan.set_episode_id("ep-404");
  EXPECT_THAT(store_->PutEpisodeReport(orphan).status().message(), HasSubstr("episode 'ep-404' does not exist"));
  r.set_completion_rate(1.5);
  EXPECT_THAT(store_->PutEpisodeReport(r).status().message(), HasSubstr("outside [0, 1]"));
  EXPECT_EQ(store_->GetEpisodeReport("ep-r")->end_reason(), "replaced") << "a refused write changes nothing";
}

TEST_P(StoreTest, AuditFiltersEachField) {
  AddModel("m1");
  AddModel("m2");
  ASSERT_OK(store_->CreateEpisode(MakeEpisode("ep-1")));
  ASSERT_OK(store_->CreateEpisode(MakeEpisode("ep-2")));
  // d1..d6 at increasing times.
  std::vector<v1::Decision> ds = {
      MakeDecision("d1", 100, "open(fridge)", "open(fridge)"),
      MakeDecision("d2", 200, "move(mango, fridge)", "close(fridge)"),
      MakeDecision("d3", 300, "close(fridge)", ""),
      MakeDecision("d4", 400, "open(fridge)", "move(mango, fridge)"),
      MakeDecision("d5", 500, "open(fridge)", ""),
      MakeDecision("d6", 600, "close(fridge)", "close(fridge)"),
  };
  ds[0].set_episode_id("ep-1");
  ds[1].set_episode_id("ep-1");
  ds[2].set_episode_id("ep-2");
  ds[3].set_robot_id("panda-2");
  ds[4].set_model_version("m2");
  *ds[5].mutable_path()->add_steps() = Step(4, "mango_in_fridge", 0.5, 0.7, v1::CONCEPT_COPY_HISTORY);
  ds[1].mutable_path()->mutable_steps(0)->set_concept_name("mango_in_hand");
  for (const auto& d : ds) ASSERT_OK(store_->PutDecision(d));
  v1::Intervention iv;
  iv.set_decision_id("d3");
  iv.add_edits()->set_concept_name("door_open");
  ASSERT_OK(store_->PutIntervention(iv));

  auto ids = [&](auto&& setup) {
    v1::AuditRequest q;
    setup(q);
    return Ids(AuditAll(q));
  };
  EXPECT_THAT(ids([](auto&) {}), ElementsAre("d1", "d2", "d3", "d4", "d5", "d6"));
  EXPECT_THAT(ids([](auto& q) { q.set_episode_id("ep-1"); }), ElementsAre("d1", "d2"));
  EXPECT_THAT(ids([](auto& q) { q.set_robot_id("panda-2"); }), ElementsAre("d4"));
  EXPECT_THAT(ids([](auto& q) { *q.mutable_since() = Ts(300); }), ElementsAre("d3", "d4", "d5", "d6"));
  EXPECT_THAT(ids([](auto& q) { *q.mutable_until() = Ts(300); }), ElementsAre("d1", "d2"));
  EXPECT_THAT(ids([](auto& q) {
                *q.mutable_since() = Ts(200);
                *q.mutable_until() = Ts(400);
              }),
              ElementsAre("d2", "d3"));
  EXPECT_THAT(ids([](auto& q) { q.set_model_version("m2"); }), ElementsAre("d5"));
  EXPECT_THAT(ids([](auto& q) { q.set_predicted_skill("open(fridge)"); }), ElementsAre("d1", "d4", "d5"));
  EXPECT_THAT(ids([](auto& q) { q.set_expected_skill("close(fridge)"); }), ElementsAre("d2", "d6"));
  EXPECT_THAT(ids([](auto& q) { q.set_mismatch_only(true); }), ElementsAre("d2", "d4"));
  EXPECT_THAT(ids([](auto& q) { q.set_concept_on_path("mango_in_fridge"); }), ElementsAre("d6"));
  EXPECT_THAT(ids([](auto& q) { q.set_concept_on_path("mango_in_hand"); }), ElementsAre("d2"));
  EXPECT_THAT(ids([](auto& q) { q.set_concept_on_path("door_open"); }), ElementsAre("d1", "d3", "d4", "d5", "d6"));
  EXPECT_THAT(ids([](auto& q) { q.set_intervened(1); }), ElementsAre("d3"));
  EXPECT_THAT(ids([](auto& q) { q.set_intervened(2); }), ElementsAre("d1", "d2", "d4", "d5", "d6"));
  EXPECT_THAT(ids([](auto& q) {
                q.set_predicted_skill("open(fridge)");
                q.set_mismatch_only(true);
                q.set_robot_id("panda-2");
              }),
              ElementsAre("d4"));
  EXPECT_TRUE(ids([](auto& q) { q.set_episode_id("nope"); }).empty());

  // Audited decisions carry their full content.
  v1::AuditRequest q;
  q.set_intervened(1);
  auto got = AuditAll(q);
  ASSERT_EQ(got.size(), 1u);
  v1::Decision want = ds[2];
  want.set_intervened(true);
  EXPECT_TRUE(MessageDifferencer::Equals(got[0], want)) << got[0].DebugString();

  v1::AuditRequest bad;
  bad.set_intervened(3);
  auto noop = [](const v1::AuditPage&) { return absl::OkStatus(); };
  EXPECT_THAT(store_->Audit(bad, noop).message(), HasSubstr("audit.intervened"));
  bad.set_intervened(0);
  bad.set_page_size(-1);
  EXPECT_EQ(store_->Audit(bad, noop).code(), absl::StatusCode::kInvalidArgument);
  bad.set_page_size(0);
  *bad.mutable_since() = Ts(500);
  *bad.mutable_until() = Ts(100);
  EXPECT_EQ(store_->Audit(bad, noop).code(), absl::StatusCode::kInvalidArgument);
}

TEST_P(StoreTest, AuditPagesByTimeThenIdWithALimit) {
  AddModel("m1");
  // 25 decisions; pairs share a timestamp so the id breaks ties.
  for (int i = 24; i >= 0; --i) {
    ASSERT_OK(store_->PutDecision(MakeDecision(std::string("d") + static_cast<char>('a' + i), 1000 + i / 2, "open(fridge)")));
  }
  std::vector<std::string> want;
  for (int i = 0; i < 25; ++i) want.push_back(std::string("d") + static_cast<char>('a' + i));

  v1::AuditRequest q;
  q.set_page_size(10);
  std::vector<int> sizes;
  EXPECT_EQ(Ids(AuditAll(q, &sizes)), want);
  EXPECT_THAT(sizes, ElementsAre(10, 10, 5));

  q.set_page_size(5);
  sizes.clear();
  EXPECT_EQ(Ids(AuditAll(q, &sizes)), want);
  EXPECT_THAT(sizes, ElementsAre(5, 5, 5, 5, 5));  // the fifth page knows it is the last

  q.set_limit(12);
  sizes.clear();
  auto limited = Ids(AuditAll(q, &sizes));
  EXPECT_EQ(limited, std::vector<std::string>(want.begin(), want.begin() + 12));
  EXPECT_THAT(sizes, ElementsAre(5, 5, 2));

  q.set_limit(0);
  q.set_page_size(5000);  // capped at 1000
  sizes.clear();
  AuditAll(q, &sizes);
  EXPECT_THAT(sizes, ElementsAre(25));

  v1::AuditRequest none;
  none.set_model_version("nope");
  sizes.clear();
  EXPECT_TRUE(AuditAll(none, &sizes).empty());
  EXPECT_THAT(sizes, ElementsAre(0));  // one empty, last page

  // Stopping from the callback.
  int pages = 0;
  q.set_page_size(5);
  EXPECT_EQ(store_->Audit(q,
                          [&](const v1::AuditPage&) {
                            ++pages;
                            return absl::CancelledError("client went away");
                          })
                .code(),
            absl::StatusCode::kCancelled);
  EXPECT_EQ(pages, 1);
}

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

}  // namespace
}  // namespace concepttree::store
