// The fixture of the Store tests (one test file per aggregate: concept_sets_test.cc,
// episodes_test.cc, labels_features_test.cc, models_test.cc, decisions_test.cc,
// commands_test.cc, store_test.cc): a Store on an injected clock with helpers that build
// episodes, frames, models and decisions.
//
//   TEST_P(StoreTest, Something) { ASSERT_OK(store_->CreateEpisode(MakeEpisode("ep-1"))); }   // memory + file
//   TEST_F(StoreFileTest, Something) { ... }                                               // file only
//
// StoreTest is instantiated once, in store_test.cc (MemoryAndFile/StoreTest.<name>/Memory|File).
// The fixture classes live in a named namespace so that every test file shares them.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/strings/str_cat.h"
#include <functional>

#include "absl/time/time.h"
#include "common/store/store.h"
#include "gtest/gtest.h"
#include "tests/store/store_test_util.h"

#define ASSERT_OK(expr)                                                     \
  do {                                                                      \
    const auto& ct_s_ = (expr);                                             \
    ASSERT_TRUE(ct_s_.ok()) << ::concepttree::store::testing::StatusOf(ct_s_); \
  } while (0)

namespace concepttree::store::testing {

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

  // `adjust` changes the options before the store opens (a size cap, read-only, ...).
  void Reopen(const std::function<void(StoreOptions&)>& adjust = {}) {
    store_.reset();
    StoreOptions opt;
    if (on_file()) opt.database.path = db_path();
    opt.clock = [this] { return absl::FromUnixSeconds(1700000000) + absl::Seconds(tick_++); };
    if (adjust) adjust(opt);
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

  std::vector<v1::Decision> AuditAll(const store::AuditQuery& q, std::vector<int>* page_sizes = nullptr) {
    std::vector<v1::Decision> out;
    int expect_page = 0;
    bool saw_last = false;
    absl::Status s = store_->Audit(q, [&](const store::AuditPage& page) {
      EXPECT_FALSE(saw_last) << "a page after the last one";
      EXPECT_EQ(page.page, expect_page++);
      saw_last = page.last;
      if (page_sizes) page_sizes->push_back(static_cast<int>(page.decisions.size()));
      for (const auto& d : page.decisions) out.push_back(d);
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

  TempDir dir_;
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

}  // namespace concepttree::store::testing
