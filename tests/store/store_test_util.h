// Helpers shared by the store tests: temporary directories, a small valid model file,
// PNG-signed image bytes and decisions.
#pragma once

#include <unistd.h>

#include <atomic>
#include <filesystem>
#include <string>

#include "absl/strings/str_cat.h"
#include "absl/time/time.h"
#include "common/model/model_file.h"
#include "common/tree/tree_learner.h"
#include "concepttree/v1/common.pb.h"
#include "concepttree/v1/model.pb.h"
#include "gtest/gtest.h"

namespace concepttree::store::testing {

// A fresh directory under the gtest temp dir, removed on destruction.
class TempDir {
 public:
  TempDir() {
    static std::atomic<int> counter{0};
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    std::string name = info ? absl::StrCat(info->test_suite_name(), ".", info->name()) : "store";
    for (char& c : name)
      if (c == '/') c = '_';
    path_ = std::filesystem::path(::testing::TempDir()) /
            absl::StrCat("ct_store_", name, "_", ::getpid(), "_", counter.fetch_add(1));
    std::filesystem::remove_all(path_);
    std::filesystem::create_directories(path_);
  }
  ~TempDir() {
    std::error_code ec;
    std::filesystem::remove_all(path_, ec);
  }
  const std::filesystem::path& path() const { return path_; }
  std::string file(const std::string& name) const { return (path_ / name).string(); }

 private:
  std::filesystem::path path_;
};

// Bytes that pass the store's PNG signature check (the store never decodes images).
inline std::string FakePng(const std::string& payload) { return std::string("\x89PNG\r\n\x1a\n", 8) + payload; }

// A valid history model over concepts {door_open}, tree fitted on four rows.
inline v1::ModelFile SampleModel(const std::string& task = "fruits-snacks") {
  tree::TrainingSet t;
  t.feature_names = {"prev_door_open", "door_open"};
  t.values = {0.1, 0.2, 0.9, 0.8, 0.2, 0.9, 0.7, 0.1};
  t.labels = {"open(fridge)", "move(mango, fridge)", "close(fridge)", "open(fridge)"};
  auto tr = tree::FitDecisionTree(t, {});
  EXPECT_TRUE(tr.ok()) << tr.status();
  v1::ModelFile m;
  model::TreeToProto(*tr, m.mutable_tree());
  m.set_format_version(model::kModelFormatVersion);
  m.set_history(true);
  m.mutable_concept_set()->set_task(task);
  m.mutable_concept_set()->set_version(1);
  m.mutable_concept_set()->add_names("door_open");
  m.mutable_encoder()->set_id("classic");
  m.mutable_encoder()->set_version("1");
  (*m.mutable_training()->mutable_metrics())["val_step_accuracy"] = 0.75;
  return m;
}

inline google::protobuf::Timestamp Ts(int64_t seconds, int32_t nanos = 0) {
  google::protobuf::Timestamp t;
  t.set_seconds(seconds);
  t.set_nanos(nanos);
  return t;
}

inline v1::PathStep Step(int node, const std::string& concept_name, double threshold, double value,
                         v1::ConceptCopy copy = v1::CONCEPT_COPY_CURRENT) {
  v1::PathStep s;
  s.set_node(node);
  s.set_feature(copy == v1::CONCEPT_COPY_HISTORY ? 0 : 1);
  s.set_concept_name(concept_name);
  s.set_copy(copy);
  s.set_threshold(threshold);
  s.set_value(value);
  s.set_branch(value <= threshold ? v1::BRANCH_LEFT : v1::BRANCH_RIGHT);
  return s;
}

}  // namespace concepttree::store::testing
