// The paper's encoder through the product's ONNX path (issue 11 item 6): torchvision's
// ResNet-18 with untrained weights, exported by scripts/export_resnet18.py with Debian's
// python3-torch (tests/encoder/resnet18_reference.py), read by the ONNX encoder (OpenCV dnn).
// (1) Its 512-d network output matches torch's on the same frames and weights (max abs
// difference printed and bounded). (2) A ConceptTree trained on its features (the default
// read: last feature map, pyramid-pooled) records the file by its SHA-256, and the serving side
// (pipeline::EncoderForModel over a model directory, what the concept service does) rebuilds the
// same encoder from the model file and makes the same decisions.
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>

#include <unistd.h>

#include "absl/strings/str_format.h"
#include "common/encoder/encoder.h"
#include "common/image/image.h"
#include "common/pipeline/concept_tree.h"
#include "common/pipeline/encoder_record.h"
#include "gtest/gtest.h"
#include "tests/encoder/scenes.h"
#include "tests/encoder/test_models.h"

namespace concepttree::encoder {
namespace {

namespace fs = std::filesystem;
constexpr int kSide = 224;

std::string Python() {
  const char* v = std::getenv("CT_PYTHON");
  return (v != nullptr && *v != '\0') ? std::string(v) : std::string(CT_ENCODER_TEST_PYTHON);
}

// Frames of the test kitchen, centre-cropped and resized to the network's side.
std::vector<cv::Mat> Frames() {
  std::vector<cv::Mat> out;
  for (int i = 0; i < 4; ++i) {
    testing_scenes::Scene s;
    s.fridge_open = i % 2 == 1;
    s.fruit_x = 400 + 120 * i;
    s.noise_seed = static_cast<uint64_t>(i + 1);
    absl::StatusOr<cv::Mat> m = image::ResizeSquare(testing_scenes::RenderPreprocessed(s), kSide);
    EXPECT_TRUE(m.ok()) << m.status();
    out.push_back(*m);
  }
  return out;
}

struct Exported {
  std::string onnx;
  std::vector<std::vector<float>> torch_features;
};

// Exports the seeded ResNet-18 and returns torch's features of `frames`.
Exported ExportWithTorch(const std::vector<cv::Mat>& frames, const std::string& dir) {
  Exported e;
  e.onnx = dir + "/resnet18_random.onnx";
  std::string cmd = absl::StrFormat("'%s' '%s/resnet18_reference.py' --seed 0 --onnx '%s' --side %d --features '%s/t.f32'",
                                    Python(), CT_ENCODER_TEST_DIR, e.onnx, kSide, dir);
  for (size_t i = 0; i < frames.size(); ++i) {
    const std::string path = absl::StrFormat("%s/frame%d.rgb", dir, i);
    std::ofstream(path, std::ios::binary)
        .write(reinterpret_cast<const char*>(frames[i].data), static_cast<std::streamsize>(frames[i].total() * 3));
    cmd += " '" + path + "'";
  }
  const std::string log = dir + "/reference.log";
  const int rc = std::system((cmd + " >'" + log + "' 2>&1").c_str());
  std::ifstream lin(log);
  const std::string out((std::istreambuf_iterator<char>(lin)), std::istreambuf_iterator<char>());
  std::printf("%s", out.c_str());
  EXPECT_EQ(rc, 0) << "needs python3-torch, python3-torchvision and python3-onnx (scripts/setup.sh)\n" << cmd << "\n" << out;
  std::ifstream in(dir + "/t.f32", std::ios::binary);
  for (size_t i = 0; i < frames.size() && in; ++i) {
    std::vector<float> row(512);
    in.read(reinterpret_cast<char*>(row.data()), static_cast<std::streamsize>(row.size() * sizeof(float)));
    if (in) e.torch_features.push_back(std::move(row));
  }
  return e;
}

class Resnet18Torch : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new std::string(testing_models::OutputDir() + "/resnet18." + std::to_string(::getpid()));
    fs::create_directories(*dir_);
    frames_ = new std::vector<cv::Mat>(Frames());
    exported_ = new Exported(ExportWithTorch(*frames_, *dir_));
  }
  static void TearDownTestSuite() {
    std::error_code ec;
    fs::remove_all(*dir_, ec);
    delete exported_;
    delete frames_;
    delete dir_;
  }
  static std::string* dir_;
  static std::vector<cv::Mat>* frames_;
  static Exported* exported_;
};
std::string* Resnet18Torch::dir_ = nullptr;
std::vector<cv::Mat>* Resnet18Torch::frames_ = nullptr;
Exported* Resnet18Torch::exported_ = nullptr;

TEST_F(Resnet18Torch, NetworkOutputMatchesTorch) {
  ASSERT_EQ(exported_->torch_features.size(), frames_->size());
  EncoderSpec spec;
  spec.kind = "onnx";
  spec.model_path = exported_->onnx;
  spec.input_size = kSide;
  spec.output_layer = std::string(kNetworkOutput);
  auto enc = CreateEncoder(spec);
  ASSERT_TRUE(enc.ok()) << enc.status();
  ASSERT_EQ((*enc)->dim(), 512);
  double max_diff = 0, max_value = 0;
  for (size_t i = 0; i < frames_->size(); ++i) {
    auto f = (*enc)->Encode((*frames_)[i]);
    ASSERT_TRUE(f.ok()) << f.status();
    for (size_t k = 0; k < 512; ++k) {
      max_diff = std::max(max_diff, static_cast<double>(std::abs(f->values[k] - exported_->torch_features[i][k])));
      max_value = std::max(max_value, static_cast<double>(std::abs(exported_->torch_features[i][k])));
    }
  }
  std::printf("ResNet-18 (random init) on %zu frames: max |opencv - torch| = %.3g, max |torch| = %.3g\n",
              frames_->size(), max_diff, max_value);
  EXPECT_GT(max_value, 0.1);  // a real signal, not all zeros
  EXPECT_LE(max_diff, 1e-4 * std::max(1.0, max_value));
}

TEST_F(Resnet18Torch, TrainsAndServesFromTheModelFile) {
  // Training side: the encoder as the trainer builds it (default read: pyramid-pooled map).
  EncoderSpec spec;
  spec.kind = "onnx";
  spec.model_path = exported_->onnx;
  spec.input_size = kSide;
  auto enc = CreateEncoder(spec);
  ASSERT_TRUE(enc.ok()) << enc.status();
  const v1::EncoderInfo info = pipeline::DescribeEncoder(**enc, spec);
  EXPECT_FALSE(info.model_sha256().empty());

  // A one-concept task: the fridge is open (close it) or closed (open it).
  std::vector<pipeline::EpisodeData> episodes;
  for (int e = 0; e < 3; ++e) {
    pipeline::EpisodeData ep;
    ep.episode_id = absl::StrFormat("ep%d", e);
    for (int w = 0; w < 2; ++w) {
      pipeline::WindowData win;
      win.skill = w == 0 ? "open(fridge)" : "close(fridge)";
      win.features.resize(2, (*enc)->dim());
      win.labels.resize(2, 1);
      for (int f = 0; f < 2; ++f) {
        testing_scenes::Scene s;
        s.fridge_open = w == 1;
        s.fruit_x = 380 + 60 * e + 20 * f;
        s.noise_seed = static_cast<uint64_t>(100 + 10 * e + 4 * w + f);
        auto h = (*enc)->Encode(testing_scenes::RenderPreprocessed(s));
        ASSERT_TRUE(h.ok()) << h.status();
        for (int k = 0; k < (*enc)->dim(); ++k) win.features(f, k) = h->values[static_cast<size_t>(k)];
        win.labels(f, 0) = s.fridge_open ? 1 : 0;
      }
      ep.windows.push_back(std::move(win));
    }
    episodes.push_back(std::move(ep));
  }
  pipeline::TrainOptions opt;
  opt.steps = 200;
  opt.batch_size = 12;
  opt.learning_rate = 1e-2;
  opt.history = false;
  auto mf = pipeline::TrainConceptTree(episodes, {"fridge_door_open"}, "fridge", info, opt);
  ASSERT_TRUE(mf.ok()) << mf.status();
  auto trained = pipeline::ConceptTreePolicy::Load(*mf);
  ASSERT_TRUE(trained.ok()) << trained.status();

  // Serving side: the model file alone names the encoder; the ONNX file is found by its
  // SHA-256 in the model directory, under another name.
  const std::string served_dir = *dir_ + "/models";
  fs::create_directories(served_dir);
  fs::copy_file(exported_->onnx, served_dir + "/r18-copy.onnx", fs::copy_options::overwrite_existing);
  v1::EncoderInfo recorded = mf->encoder();
  recorded.set_model_path("/elsewhere/resnet18_random.onnx");  // the trainer's path, not here
  auto served = pipeline::EncoderForModel(recorded, {served_dir});
  ASSERT_TRUE(served.ok()) << served.status();
  EXPECT_EQ((*served)->version(), (*enc)->version());

  int right = 0, total = 0;
  for (int i = 0; i < 6; ++i) {
    testing_scenes::Scene s;
    s.fridge_open = i % 2 == 0;
    s.fruit_x = 420 + 50 * i;
    s.noise_seed = static_cast<uint64_t>(500 + i);
    const cv::Mat frame = testing_scenes::RenderPreprocessed(s);
    auto train_h = (*enc)->Encode(frame);
    auto serve_h = (*served)->Encode(frame);
    ASSERT_TRUE(train_h.ok() && serve_h.ok());
    EXPECT_EQ(train_h->values, serve_h->values);
    auto c = trained->Concepts(serve_h->values);
    ASSERT_TRUE(c.ok()) << c.status();
    auto d = trained->Decide(*c, nullptr);
    ASSERT_TRUE(d.ok()) << d.status();
    right += d->skill == (s.fridge_open ? "close(fridge)" : "open(fridge)");
    ++total;
  }
  std::printf("served decisions on unseen frames: %d of %d right\n", right, total);
  EXPECT_EQ(right, total);
}

}  // namespace
}  // namespace concepttree::encoder
