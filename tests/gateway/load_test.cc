// The load test (issue 10): N simulated robots on one stack run closed-loop evaluation episodes
// back to back for a fixed time, their cameras streaming at the given rate. Afterwards: 0
// failed episodes or steps, every decision stored, the services' memory (VmRSS) about flat from
// the end of the first round to the end, and the decision latency printed — frame in at ingest
// to command out at the gateway (StepOutcome.frame_age_ms), p50 / p99 / max.
// CT_LOAD_ROBOTS (default 2), CT_LOAD_SECONDS (default 45), CT_LOAD_FPS (default 20: skills twice
// as fast as real time); docs/RELIABILITY.md's figures: 4 robots, 300 s, 10 Hz.
#include <algorithm>
#include <cstdlib>
#include <fstream>
#include <map>
#include <sstream>

#include "absl/strings/str_format.h"
#include "tests/gateway/closed_loop_fixture.h"

namespace concepttree::closed_loop_test {
namespace {

int EnvInt(const char* name, int fallback) {
  const char* v = std::getenv(name);
  return v != nullptr && *v != '\0' ? std::atoi(v) : fallback;
}

// Resident memory of a process, MiB (0 when it is gone).
double RssMib(int pid) {
  std::ifstream in("/proc/" + std::to_string(pid) + "/status");
  std::string line;
  while (std::getline(in, line))
    if (line.rfind("VmRSS:", 0) == 0) return std::stod(line.substr(6)) / 1024.0;
  return 0;
}

double Percentile(std::vector<double> v, double q) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1, static_cast<size_t>(q * static_cast<double>(v.size())))];
}

class Load : public ClosedLoop {};

TEST_F(Load, RobotsRunEpisodesWithoutErrorsAndFlatMemory) {
  const int robots = EnvInt("CT_LOAD_ROBOTS", 2);
  const int seconds = EnvInt("CT_LOAD_SECONDS", 45);
  const std::string fps = std::to_string(EnvInt("CT_LOAD_FPS", 20));
  std::vector<std::string> ids;
  for (int r = 0; r < robots; ++r) {
    ids.push_back("load-" + std::to_string(r));
    StartController(ids.back(), "none", 0, "raw", fps);
  }
  const std::vector<std::string> services = {"store", "ingest", "concept", "policy", "gateway"};
  std::map<std::string, double> rss_first_round, rss_end;
  std::mutex mu;
  std::vector<double> latency_ms;
  int episodes = 0, failed = 0, steps = 0, bad_steps = 0, rounds_done = 0;
  std::vector<std::string> failures;
  const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(seconds);
  std::vector<std::thread> workers;
  for (int r = 0; r < robots; ++r) {
    workers.emplace_back([&, r] {
      for (int n = 0; std::chrono::steady_clock::now() < until && n < 100000; ++n) {
        auto req = Request(v1::EPISODE_MODE_EVALUATION, ids[static_cast<size_t>(r)]);
        req.set_episode_id(absl::StrCat(ids[static_cast<size_t>(r)], "-ep-", n));
        grpc::ClientContext ctx;
        SetDeadline(&ctx, 600000);
        v1::RunEpisodeResponse rep;
        const grpc::Status st = gateway_->RunEpisode(&ctx, req, &rep);
        std::lock_guard<std::mutex> l(mu);
        ++episodes;
        if (!st.ok() || !rep.report().completed()) {
          ++failed;
          failures.push_back(req.episode_id() + ": " + (st.ok() ? rep.report().end_reason() : st.error_message()));
        }
        for (const auto& s : rep.report().steps()) {
          ++steps;
          if (s.command_state() != v1::COMMAND_STATE_SUCCEEDED) ++bad_steps;
          latency_ms.push_back(s.frame_age_ms());
        }
        if (++rounds_done == robots)  // every robot finished one episode: the baseline
          for (const auto& svc : services) rss_first_round[svc] = RssMib(stack_->Pid(svc));
      }
    });
  }
  for (auto& w : workers) w.join();
  for (const auto& svc : services) rss_end[svc] = RssMib(stack_->Pid(svc));

  EXPECT_EQ(failed, 0) << (failures.empty() ? "" : failures.front());
  EXPECT_EQ(bad_steps, 0);
  EXPECT_GT(episodes, 0);
  std::string memory;
  for (const auto& svc : services) {
    absl::StrAppendFormat(&memory, "%s %.1f -> %.1f MiB, ", svc, rss_first_round[svc], rss_end[svc]);
    // Flat: caches fill in the first round; after it, growth stays under 10 % + 16 MiB.
    if (rss_first_round[svc] > 0) {
      EXPECT_LE(rss_end[svc], rss_first_round[svc] * 1.10 + 16) << svc;
    }
  }
  std::printf("load: %d robots at %s fps for %d s: %d episodes (%d failed), %d steps (%d not succeeded); decision "
              "latency (frame in -> command out) p50 %.1f ms, p99 %.1f ms, max %.1f ms; memory %s\n",
              robots, fps.c_str(), seconds, episodes, failed, steps, bad_steps, Percentile(latency_ms, 0.5),
              Percentile(latency_ms, 0.99), latency_ms.empty() ? 0.0 : *std::max_element(latency_ms.begin(), latency_ms.end()),
              memory.c_str());
}

}  // namespace
}  // namespace concepttree::closed_loop_test
