// Store tests: models and their activation (common/store/models.cc).
#include <string>

#include "common/store/store.h"
#include "gmock/gmock.h"
#include "google/protobuf/util/message_differencer.h"
#include "gtest/gtest.h"
#include "tests/store/store_fixture.h"

namespace concepttree::store {
namespace {

using ::google::protobuf::util::MessageDifferencer;
using ::testing::HasSubstr;
using testing::SampleModel;
using testing::StoreTest;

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

}  // namespace
}  // namespace concepttree::store
