// The operator console in a real browser (issue 14 item 5): headless chromium, driven through
// Debian's chromedriver, against the closed-loop stack (real service processes, the simulated
// cell, a model trained on its camera path) and console_service. A supervised episode runs:
// the page shows the pending decision, its path matches the stored decision concept by concept,
// the tree highlights it, an Approve click releases the step, and the audit search returns the
// episode's stored decisions. Screenshots go to build/test-output/console/ (and one is in
// docs/CONSOLE.md). Skips, saying why, only where chromium or chromedriver is not installed.
#include <chrono>
#include <filesystem>
#include <regex>
#include <thread>

#include "tests/console/webdriver.h"
#include "tests/gateway/closed_loop_fixture.h"

namespace concepttree::closed_loop_test {
namespace {

namespace fs = std::filesystem;
using console_test::WebDriver;

std::string TextOf(const nlohmann::json& v) { return v.is_string() ? v.get<std::string>() : std::string(); }

class ConsoleBrowser : public ClosedLoop {
 protected:
  // Polls `script` (a JavaScript expression) until it is truthy; its last value.
  static nlohmann::json WaitFor(WebDriver& wd, const std::string& script, int seconds = 60) {
    const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(seconds);
    nlohmann::json v;
    while (std::chrono::steady_clock::now() < until) {
      auto r = wd.Script("return " + script + ";");
      if (r.ok()) {
        v = *r;
        if (!v.is_null() && v != false && v != "" && v != 0) return v;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(200));
    }
    ADD_FAILURE() << "timed out waiting for: " << script << " (last value " << v.dump() << ")";
    return v;
  }
};

TEST_F(ConsoleBrowser, ApproveAStepAndAuditItInTheBrowser) {
  const std::string out_dir = testing::BinaryDir() + "/../test-output/console";
  fs::create_directories(out_dir);
  WebDriver wd;
  if (absl::Status s = wd.Start(out_dir + "/chromedriver.log"); absl::IsNotFound(s)) {
    GTEST_SKIP() << s.message();
  } else {
    ASSERT_TRUE(s.ok()) << s << "\n" << Tail(out_dir + "/chromedriver.log");
  }
  const std::string log = stack_->data_dir() + "/console.log";
  Child console = Spawn({testing::BinaryDir() + "/console_service", "--listen", "127.0.0.1:0", "--gateway",
                         stack_->Address("gateway"), "--store", stack_->Address("store"), "--policy",
                         stack_->Address("policy"), "--insecure"},
                        log);
  std::string url;
  for (int i = 0; i < 100 && url.empty(); ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
    std::smatch m;
    const std::string text = Tail(log);
    if (std::regex_search(text, m, std::regex("\"url\":\"(http://127\\.0\\.0\\.1:[0-9]+/)\""))) url = m[1];
  }
  ASSERT_FALSE(url.empty()) << Tail(log);

  const std::string episode = "console-supervised";
  ASSERT_TRUE(wd.Open(url + "?episode=" + episode).ok());
  auto req = Request(v1::EPISODE_MODE_SUPERVISED);
  req.set_max_steps(2);
  req.set_episode_id(episode);
  req.set_approval_timeout_ms(120000);
  v1::EpisodeReport report;
  std::thread runner([&] { report = Run(req); });
  struct Join {  // a failed assertion below ends the episode before leaving
    std::thread* t;
    std::string episode;
    ~Join() {
      if (!t->joinable()) return;
      v1::AbortEpisodeRequest a;
      a.set_episode_id(episode);
      (void)services::Call("gateway.AbortEpisode", 5000, *gateway_, &v1::GatewayService::StubInterface::AbortEpisode, a);
      t->join();
    }
  } join{&runner, episode};

  // The pending decision appears with its path; it is the stored decision, concept by concept.
  const std::string pending = TextOf(WaitFor(wd, "!document.getElementById('pending').hidden && "
                                                 "document.getElementById('pending-decision').textContent"));
  ASSERT_FALSE(pending.empty()) << Tail(log);
  WaitFor(wd, "document.getElementById('decision-id').textContent === '" + pending +
                  "' && document.querySelectorAll('#path li.step').length > 0 && "
                  "document.querySelectorAll('#tree .node.on-path').length > 0");
  auto shown = wd.Script("return Array.from(document.querySelectorAll('#path li.step')).map(li => li.dataset.concept);");
  ASSERT_TRUE(shown.ok()) << shown.status();
  v1::GetDecisionRequest gd;
  gd.set_decision_id(pending);
  auto stored = services::Call("store.GetDecision", 10000, *store_, &v1::StoreService::StubInterface::GetDecision, gd);
  ASSERT_TRUE(stored.ok()) << stored.status();
  std::vector<std::string> want;
  for (const v1::PathStep& s : stored->decision().path().steps())
    want.push_back((s.copy() == v1::CONCEPT_COPY_HISTORY ? "prev_" : "") + s.concept_name());
  EXPECT_EQ(shown->get<std::vector<std::string>>(), want);
  auto skill = wd.Text("#leaf-skill");
  ASSERT_TRUE(skill.ok());
  EXPECT_EQ(*skill, stored->decision().skill());
  auto on_path = wd.Script("return document.querySelectorAll('#tree .node.on-path').length;");
  ASSERT_TRUE(on_path.ok() && on_path->is_number());
  EXPECT_EQ(on_path->get<int>(), stored->decision().path().steps_size() + 1) << "the path's nodes and its leaf";
  EXPECT_TRUE(wd.Screenshot(out_dir + "/console_pending.png").ok());
  EXPECT_EQ(StoredCommands(episode).size(), 0u) << "nothing moves before the click";

  // Approve in the page: the step runs; the second decision waits; approve it too.
  ASSERT_TRUE(wd.Click("#approve-btn").ok());
  const std::string second =
      TextOf(WaitFor(wd, "!document.getElementById('pending').hidden && "
                         "document.getElementById('pending-decision').textContent !== '" + pending +
                         "' && document.getElementById('pending-decision').textContent"));
  ASSERT_FALSE(second.empty());
  ASSERT_TRUE(wd.Click("#approve-btn").ok());
  runner.join();
  ASSERT_EQ(report.steps_size(), 2) << report.end_reason();
  EXPECT_EQ(report.steps(0).decision_id(), pending);
  EXPECT_EQ(report.steps(1).decision_id(), second);
  for (const auto& s : report.steps()) {
    EXPECT_EQ(s.command_state(), v1::COMMAND_STATE_SUCCEEDED);
    EXPECT_EQ(s.executed_skill(), s.predicted_skill());
    EXPECT_FALSE(s.overridden());
  }

  // The audit view: the episode's stored decisions.
  ASSERT_TRUE(wd.Click("#audit-btn").ok());
  WaitFor(wd, "document.querySelectorAll('#audit-results tr.audit-row').length === 2");
  auto ids = wd.Script("return Array.from(document.querySelectorAll('#audit-results tr.audit-row'))"
                       ".map(tr => tr.dataset.decision).sort();");
  ASSERT_TRUE(ids.ok());
  std::vector<std::string> expected = {pending, second};
  std::sort(expected.begin(), expected.end());
  EXPECT_EQ(ids->get<std::vector<std::string>>(), expected);
  EXPECT_TRUE(wd.Screenshot(out_dir + "/console_audit.png").ok());
  std::printf("screenshots: %s/console_pending.png, %s/console_audit.png\n", out_dir.c_str(), out_dir.c_str());
  Terminate(&console);
}

}  // namespace
}  // namespace concepttree::closed_loop_test
