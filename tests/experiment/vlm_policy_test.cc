// The VLM-policy baseline under the paper's protocol: a scripted OpenAI-compatible VLM that
// knows each test decision frame (by its PNG's SHA-256) names the expert skill except where the
// test makes it wrong or unusable; CR and step accuracy come out exactly as the protocol counts
// them, with and without history; an endpoint that answers nothing is an error, not a CR of 0.
#include "common/experiment/vlm_policy_method.h"

#include <algorithm>
#include <map>
#include <mutex>
#include <thread>

#include "absl/strings/escaping.h"
#include "absl/strings/str_cat.h"
#include "common/experiment/experiment.h"
#include "common/image/image.h"
#include "common/util/sha256.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "httplib.h"
#include "nlohmann/json.hpp"
#include "tests/vlm/scripted_server.h"

namespace concepttree::experiment {
namespace {

using ::testing::HasSubstr;

// Answers with the skill registered for the last image of the request (422 for unknown ones).
struct FrameVlm : vlm_testing::ImageKeyedVlm {
  FrameVlm() : ImageKeyedVlm(700, 9) {}
};

TaskData SmallHeatBread() {
  auto enc = encoder::CreateEncoder({});
  EXPECT_TRUE(enc.ok());
  DataOptions o;
  o.train_episodes = 1;
  o.test_episodes = 2;
  o.frame_stride = 25;
  o.keep_test_images = true;
  auto d = CollectTaskData(sim::GetTask("heat-bread"), **enc, o);
  EXPECT_TRUE(d.ok()) << d.status();
  return *std::move(d);
}

std::string Sha(const cv::Mat& m) { return util::Sha256Hex(*image::EncodeImage(m)); }

TEST(VlmPolicy, CountsAsTheProtocolDoes) {
  const TaskData data = SmallHeatBread();
  ASSERT_EQ(data.test.size(), 2u);
  ASSERT_EQ(data.test_images.size(), 14u);  // 2 episodes x 7 steps
  FrameVlm vlm;
  for (size_t e = 0; e < 2; ++e) {
    for (size_t k = 0; k < data.test[e].steps.size(); ++k) {
      const TestStep& st = data.test[e].steps[k];
      std::string answer = nlohmann::json({{"skill", st.expected}}).dump();
      if (e == 1 && k == 3) answer = R"j({"skill": "open(microwave)"})j";  // wrong (the expert sets the switch)
      if (e == 1 && k == 5) answer = "I think the robot should move the bread.";  // never valid
      vlm.Answer(Sha(data.test_images[static_cast<size_t>(st.row)]), answer);
    }
  }
  ASSERT_EQ(data.test[1].steps[3].expected, "set(switch)");
  VlmPolicyOptions o{.endpoint = vlm.base_url(), .model = "frame-vlm"};
  o.concurrency = 2;
  auto runs = EvaluateVlmPolicy(data, o);
  ASSERT_TRUE(runs.ok()) << runs.status();
  ASSERT_EQ(runs->size(), 2u);
  for (const VlmPolicyRun& r : *runs) {
    // Episode 0 complete (7/7); episode 1 right up to step 3 (3/7): CR (1 + 3/7) / 2.
    EXPECT_NEAR(r.cr, (1.0 + 3.0 / 7.0) / 2, 1e-12) << r.history;
    EXPECT_NEAR(r.step_accuracy, 12.0 / 14.0, 1e-12);
    EXPECT_EQ(r.decisions, 14);
    EXPECT_EQ(r.unanswered, 1);
    EXPECT_THAT(r.first_failure, HasSubstr("invalid answer: the reply is not valid JSON"));
    EXPECT_EQ(r.requests, 15);  // the invalid one asked twice
    EXPECT_EQ(r.prompt_tokens, 15 * 700);
    EXPECT_EQ(r.model, "image-keyed-vlm");
  }
  EXPECT_FALSE((*runs)[0].history);
  EXPECT_TRUE((*runs)[1].history);
  // With history every step after the first is shown two frames.
  const std::vector<int> images = vlm.images_per_request();
  EXPECT_EQ(std::count(images.begin(), images.end(), 1), 15 + 2);
  EXPECT_EQ(std::count(images.begin(), images.end(), 2), 15 - 2);
}

TEST(VlmPolicy, AnEndpointThatAnswersNothingIsAnError) {
  const TaskData data = SmallHeatBread();
  FrameVlm vlm;  // knows no frame: 422 for every request
  auto runs = EvaluateVlmPolicy(data, {.endpoint = vlm.base_url(), .model = "m"});
  ASSERT_FALSE(runs.ok());
  EXPECT_EQ(runs.status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_THAT(runs.status().message(), HasSubstr("answered none of 14 decisions"));
  EXPECT_THAT(EvaluateVlmPolicy(data, {.endpoint = "ftp://x", .model = "m"}).status().message(), HasSubstr("ftp://x"));
  TaskData no_images = data;
  no_images.test_images.clear();
  EXPECT_THAT(EvaluateVlmPolicy(no_images, {.endpoint = vlm.base_url(), .model = "m"}).status().message(),
              HasSubstr("keep_test_images"));
}

}  // namespace
}  // namespace concepttree::experiment
