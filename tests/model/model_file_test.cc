#include "common/model/model_file.h"

#include "common/tree/tree_learner.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace concepttree::model {
namespace {

using ::testing::HasSubstr;

v1::ModelFile SampleModel() {
  tree::TrainingSet t;
  t.feature_names = {"prev_door_open", "door_open"};
  t.values = {0.1, 0.2, 0.9, 0.8, 0.2, 0.9, 0.7, 0.1};
  t.labels = {"open(fridge)", "move(mango, fridge)", "close(fridge)", "open(fridge)"};
  auto tr = tree::FitDecisionTree(t, {});
  EXPECT_TRUE(tr.ok());
  v1::ModelFile m;
  TreeToProto(*tr, m.mutable_tree());
  m.set_history(true);
  m.mutable_concept_set()->add_names("door_open");
  m.mutable_concept_set()->set_task("fruits-snacks");
  auto* cl = m.mutable_concept_layer();
  cl->set_num_concepts(1);
  cl->set_feature_dim(3);
  for (double w : {0.5, -1.0, 2.0}) cl->add_weights(w);
  cl->add_scale(1.5);
  cl->add_offset(-0.25);
  m.mutable_encoder()->set_id("classic");
  m.mutable_encoder()->set_dim(3);
  return m;
}

TEST(ModelFile, RoundTripsEveryField) {
  const v1::ModelFile m = SampleModel();
  const std::string bytes = SerializeModelFile(m);
  auto back = ParseModelFile(bytes);
  ASSERT_TRUE(back.ok()) << back.status();
  EXPECT_EQ(back->format_version(), kModelFormatVersion);
  EXPECT_EQ(back->tree().SerializeAsString(), m.tree().SerializeAsString());
  EXPECT_EQ(back->concept_layer().weights(2), 2.0);
  auto t = TreeFromProto(back->tree());
  ASSERT_TRUE(t.ok());
  EXPECT_EQ(t->classes[t->Predict(std::vector<double>{0.9, 0.8})], "move(mango, fridge)");
}

TEST(ModelFile, RejectsTruncatedForeignNewerAndCorrupt) {
  const std::string bytes = SerializeModelFile(SampleModel());
  EXPECT_THAT(ParseModelFile(bytes.substr(0, bytes.size() - 5), "m.pb").status().message(),
              HasSubstr("m.pb: model file is truncated"));
  EXPECT_THAT(ParseModelFile(bytes.substr(0, 10)).status().message(), HasSubstr("truncated"));
  EXPECT_THAT(ParseModelFile("\x89PNG\r\n\x1a\n....").status().message(), HasSubstr("not a ConceptTree model file"));
  EXPECT_THAT(ParseModelFile("").status().message(), HasSubstr("not a ConceptTree model file"));
  std::string newer = bytes;
  newer[8] = static_cast<char>(kModelFormatVersion + 1);
  auto s = ParseModelFile(newer).status();
  EXPECT_EQ(s.code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_THAT(s.message(), HasSubstr("newer than this build reads"));
  std::string corrupt = bytes;
  corrupt[corrupt.size() - 3] ^= 0x5A;
  EXPECT_THAT(ParseModelFile(corrupt).status().message(), HasSubstr("checksum mismatch"));
  EXPECT_THAT(ParseModelFile(bytes + "xx").status().message(), HasSubstr("trailing bytes"));
}

TEST(ModelFile, ValidatesShapes) {
  v1::ModelFile m = SampleModel();
  m.mutable_concept_layer()->add_weights(1.0);
  EXPECT_THAT(ValidateModelFile(m).message(), HasSubstr("do not match its shape 1 x 3"));
  m = SampleModel();
  m.set_history(false);
  EXPECT_THAT(ValidateModelFile(m).message(), HasSubstr("tree takes 2 inputs"));
  m = SampleModel();
  m.mutable_tree()->set_children_left(0, 0);
  EXPECT_THAT(ValidateModelFile(m).message(), HasSubstr("invalid tree"));
  // A model that fails validation is never written.
  EXPECT_FALSE(WriteModelFile(::testing::TempDir() + "/bad.pb", m).ok());
}

}  // namespace
}  // namespace concepttree::model
