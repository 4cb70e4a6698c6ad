// A lab's recording through the whole product path from the command line (issue 11 "Done
// when"): an mp4 of simulated side-camera frames written with OpenCV's VideoWriter and a
// segments CSV -> `ctree store import-recording` -> `ctree label` against an OpenAI-compatible
// VLM (scripted here, answering the scene's truth for each window's first frame) -> `ctree
// train --annotator vlm --activate` -> `ctree predict`. Store, concept, policy, trainer and
// labeler run as processes on loopback.
#include <sys/wait.h>

#include <filesystem>
#include <fstream>
#include <map>
#include <mutex>
#include <thread>

#include "absl/strings/escaping.h"
#include "absl/strings/str_cat.h"
#include "common/image/image.h"
#include "common/sim/episode.h"
#include "common/util/sha256.h"
#include "concepttree/v1/store.grpc.pb.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "httplib.h"
#include "nlohmann/json.hpp"
#include "services/common/rpc.h"
#include "tests/services/local_stack.h"
#include "tests/vlm/scripted_server.h"
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

namespace concepttree {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;
constexpr char kTask[] = "heat-bread";

std::pair<int, std::string> Ctree(const std::vector<std::string>& args) { return testing::RunCtree(args); }

TEST(RecordingImport, AnMp4IsImportedLabelledTrainedOnAndServed) {
  auto s = testing::LocalStack::Start({"store", "concept", "policy", "trainer", "labeler"});
  ASSERT_TRUE(s.ok()) << s.status();
  std::unique_ptr<testing::LocalStack> stack = *std::move(s);
  const std::vector<std::string> addr = {"--store", stack->Address("store"), "--concept", stack->Address("concept"),
                                         "--policy", stack->Address("policy"), "--trainer", stack->Address("trainer"),
                                         "--labeler", stack->Address("labeler")};
  const auto with = [&](std::vector<std::string> args) {
    args.insert(args.end(), addr.begin(), addr.end());
    return args;
  };
  const fs::path dir = fs::path(stack->data_dir()) / "recording";
  fs::create_directories(dir);

  // The simulated side camera: the expert episode's full 1280x720 frames, as a lab's camera
  // would record them (here at 10 frames/s, shrunk to 640x360 to keep the file small).
  sim::EpisodeOptions eo;
  eo.frames = sim::FrameStorage::kFull;
  eo.labels = false;
  eo.similarity = false;
  auto ep = sim::GenerateEpisode(kTask, sim::Split::kTrain, 3, eo);
  ASSERT_TRUE(ep.ok()) << ep.status();
  const std::string video = (dir / "panda-run.mp4").string();
  std::string segments = "skill,start_frame\n";
  {
    cv::VideoWriter w(video, cv::CAP_FFMPEG, cv::VideoWriter::fourcc('m', 'p', '4', 'v'), 10, cv::Size(640, 360));
    ASSERT_TRUE(w.isOpened());
    for (const sim::SkillWindow& win : ep->windows) {
      absl::StrAppend(&segments, "\"", win.skill, "\",", win.first_frame, "\n");
      for (const cv::Mat& rgb : win.frames) {
        cv::Mat small, bgr;
        cv::resize(rgb, small, cv::Size(640, 360), 0, 0, cv::INTER_AREA);
        cv::cvtColor(small, bgr, cv::COLOR_RGB2BGR);
        w.write(bgr);
      }
    }
  }
  std::ofstream(dir / "segments.csv") << segments;
  ASSERT_TRUE(image::EncodeImage(ep->windows[0].frames[0]).ok());
  std::ofstream(dir / "frame.png", std::ios::binary) << *image::EncodeImage(ep->windows[0].frames[0]);

  auto [code, out] = Ctree(with({"store", "init-task", "--task", kTask}));
  ASSERT_EQ(code, 0) << out;
  std::tie(code, out) = Ctree(with({"store", "import-recording", "--task", kTask, "--video", video, "--segments",
                                    (dir / "segments.csv").string(), "--episode-id", "lab-run-1", "--staging",
                                    (fs::path(stack->data_dir()) / "imports").string()}));
  ASSERT_EQ(code, 0) << out;
  EXPECT_THAT(out, HasSubstr(absl::StrCat("imported lab-run-1: task heat-bread, split train, ", ep->windows.size(),
                                          " skills, ", ep->num_frames(), " frames at 10 Hz (from 640x360, crop 360")));
  EXPECT_TRUE(fs::is_empty(fs::path(stack->data_dir()) / "imports")) << "the staging copy is removed";

  // The VLM knows the truth of each window's first frame, as the store holds it.
  vlm_testing::ImageKeyedVlm vlm(500, 40);  // knows each window's first frame
  auto store = v1::StoreService::NewStub(services::MakeChannel(stack->Address("store")));
  {
    v1::ListFramesRequest fr;
    fr.set_episode_id("lab-run-1");
    fr.set_with_images(true);
    fr.set_decision_frames_only(true);
    grpc::ClientContext ctx;
    services::SetDeadline(&ctx, 20000);
    auto reader = store->ListFrames(&ctx, fr);
    v1::ListFramesResponse item;
    int n = 0;
    const auto& names = sim::GetTask(kTask).concepts;
    while (reader->Read(&item)) {
      const v1::Frame& f = item.frame();
      const sim::ConceptTruth& truth = ep->windows[f.step()].truth[0];
      nlohmann::json answer = nlohmann::json::object();
      for (size_t k = 0; k < names.size(); ++k) answer[names[k]] = truth.value[k] ? 1 : 0;
      vlm.Answer(util::Sha256Hex(f.image()), answer.dump());
      ++n;
    }
    ASSERT_TRUE(reader->Finish().ok());
    ASSERT_EQ(n, static_cast<int>(ep->windows.size()));
  }
  std::tie(code, out) = Ctree(with({"label", "--task", kTask, "--endpoint", vlm.base_url(), "--model", "truth-vlm",
                                    "--rate", "50"}));
  ASSERT_EQ(code, 0) << out;
  EXPECT_THAT(out, HasSubstr(absl::StrCat(ep->windows.size(), " labelled (0 from the cache), 0 failed")));
  EXPECT_THAT(out, HasSubstr(absl::StrCat("cost: ", ep->windows.size(), " requests, ", 500 * ep->windows.size(),
                                          " prompt + ", 40 * ep->windows.size(), " completion tokens")));

  std::tie(code, out) = Ctree(with({"train", "--task", kTask, "--annotator", "vlm", "--steps", "300", "--activate"}));
  ASSERT_EQ(code, 0) << out;
  EXPECT_THAT(out, HasSubstr("registered"));

  std::tie(code, out) = Ctree(with({"predict", "--task", kTask, "--image", (dir / "frame.png").string()}));
  ASSERT_EQ(code, 0) << out;
  bool a_skill = false;
  for (const std::string& skill : sim::GetTask(kTask).skills) a_skill |= out.find(skill) != std::string::npos;
  EXPECT_TRUE(a_skill) << out;

  // A bad segments file is named and stores nothing.
  std::ofstream(dir / "bad.csv") << "skill,start_frame\nopen(microwave),0\nfly(away),10\n";
  std::tie(code, out) = Ctree(with({"store", "import-recording", "--task", kTask, "--video", video, "--segments",
                                    (dir / "bad.csv").string(), "--episode-id", "lab-run-2", "--staging",
                                    (fs::path(stack->data_dir()) / "imports").string()}));
  EXPECT_NE(code, 0);
  EXPECT_THAT(out, HasSubstr("segments line 3: unknown skill 'fly(away)'"));
  v1::GetEpisodeRequest ge;
  ge.set_episode_id("lab-run-2");
  EXPECT_EQ(services::Call("GetEpisode", 5000, *store, &v1::StoreService::StubInterface::GetEpisode, ge).status().code(),
            absl::StatusCode::kNotFound);
}

}  // namespace
}  // namespace concepttree
