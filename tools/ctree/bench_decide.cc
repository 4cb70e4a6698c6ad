#include "tools/ctree/bench_decide.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <memory>
#include <mutex>
#include <thread>

#include "absl/strings/str_cat.h"
#include "common/image/image.h"
#include "common/sim/render.h"
#include "common/sim/scene.h"
#include "common/sim/state.h"
#include "common/sim/task.h"
#include "common/util/elapsed.h"
#include "common/util/status_macros.h"
#include "concepttree/v1/gateway.grpc.pb.h"
#include "concepttree/v1/ingest.grpc.pb.h"
#include "concepttree/v1/policy.grpc.pb.h"
#include "concepttree/v1/store.grpc.pb.h"
#include "services/common/rpc.h"
#include "services/common/security.h"
#include "services/common/server.h"
#include "services/sim_controller/bench_robot.h"
#include "services/sim_controller/controller_client.h"
#include "services/sim_controller/sim_frames.h"

namespace concepttree::cli {
namespace {

using Clock = std::chrono::steady_clock;

// The decision frame before every step of the expert sequence (test split, seed 0), as the
// camera sends it (`wire`) and as ingest hands it on (`prepared`: 256x256 raw RGB8).
struct BenchFrames {
  std::vector<v1::Frame> wire, prepared;
};

absl::StatusOr<BenchFrames> RenderDecisionFrames(const std::string& task_id, const std::string& encoding) {
  ASSIGN_OR_RETURN(const sim::TaskSpec* task, sim::FindTask(task_id));
  ASSIGN_OR_RETURN(simctl::FrameEncoding enc, simctl::ParseFrameEncoding(encoding));
  const sim::SceneModel model(task->task_id, sim::SampleVariation(task->task_id, sim::Split::kTest, 0));
  const sim::Renderer renderer(model.layout(), model.variation());
  sim::State state = sim::State::Initial(task->task_id);
  BenchFrames out;
  for (size_t k = 0; k < task->expert_sequence.size(); ++k) {
    simctl::CameraFrame cf;
    cf.rgb = renderer.Render(model.RestPose(state), k * sim::kWindowFrames);
    ASSIGN_OR_RETURN(v1::Frame wire, simctl::ToWireFrame(cf, "bench", "side", {.encoding = enc}));
    out.wire.push_back(std::move(wire));
    ASSIGN_OR_RETURN(image::PreprocessedFrame p, image::Preprocess(cf.rgb));
    v1::Frame prepared;
    prepared.set_image(reinterpret_cast<const char*>(p.image.data), p.image.total() * p.image.elemSize());
    prepared.set_encoding(v1::IMAGE_ENCODING_RAW_RGB8);
    prepared.set_width(p.image.cols);
    prepared.set_height(p.image.rows);
    out.prepared.push_back(std::move(prepared));
    ASSIGN_OR_RETURN(state, state.Apply(task->expert_sequence[k]));
  }
  return out;
}

absl::StatusOr<std::vector<std::string>> LibrarySkills(const StackAddresses& addr, const std::string& task) {
  auto store = v1::StoreService::NewStub(services::MakeChannel(addr.store));
  v1::GetSkillLibraryRequest req;
  req.set_task(task);
  ASSIGN_OR_RETURN(auto r, services::Call("store.GetSkillLibrary", 10000, *store,
                                          &v1::StoreService::StubInterface::GetSkillLibrary, req));
  std::vector<std::string> skills;
  for (const auto& s : r.library().skills()) skills.push_back(s.name());
  return skills;
}

// Shared by the driver threads.
struct Tally {
  std::mutex mu;
  DecideBenchResult r;
  void Error(const std::string& what) {
    std::lock_guard<std::mutex> lock(mu);
    ++r.errors;
    if (r.error_samples.size() < 5) r.error_samples.push_back(what);
  }
};

void AddHops(const v1::DecisionTimings& t, DecideBenchResult& r) {
  const std::pair<const char*, double> hops[] = {
      {"ingest (decode, crop, resize)", t.ingest_ms()}, {"frame ready -> gateway", t.frame_wait_ms()},
      {"concept: decode", t.decode_ms()},               {"concept: encoder", t.encode_ms()},
      {"concept: concept layer", t.concept_layer_ms()}, {"policy -> concept call", t.concept_ms()},
      {"tree", t.tree_ms()},                            {"store decision", t.store_ms()},
      {"gateway -> policy call", t.predict_ms()},       {"command record (PENDING)", t.command_record_ms()},
      {"command -> controller", t.command_ms()}};
  for (const auto& [name, ms] : hops) r.hop_ms[name].push_back(ms);
}

// One robot's episodes until `until`.
void DriveRobot(const DecideBenchOptions& o, const std::string& robot_id, simctl::BenchRobot& robot,
                Clock::time_point until, Tally& tally) {
  auto gateway = v1::GatewayService::NewStub(services::MakeChannel(o.addresses.gateway));
  while (Clock::now() < until) {
    // An episode started before the end may finish after it: its steps at a third of the rate, and
    // half a minute more.
    const int deadline_ms = static_cast<int>(o.episode_steps * 3000.0 / o.hz) + 30000;
    v1::RunEpisodeRequest req;
    req.set_task(o.task);
    req.set_robot_id(robot_id);
    req.set_mode(v1::EPISODE_MODE_AUTONOMOUS);
    req.set_max_steps(o.episode_steps);
    req.set_split("bench");
    auto run = services::Call("gateway.RunEpisode", deadline_ms, *gateway,
                              &v1::GatewayService::StubInterface::RunEpisode, req);
    if (!run.ok()) {
      tally.Error(absl::StrCat(robot_id, ": ", run.status().message()));
      std::this_thread::sleep_for(std::chrono::milliseconds(200));
      continue;
    }
    const v1::EpisodeReport& rep = run->report();
    std::lock_guard<std::mutex> lock(tally.mu);
    ++tally.r.episodes;
    for (const auto& s : rep.steps()) {
      if (s.decision_id().empty()) continue;
      ++tally.r.decisions;
      const auto sent = robot.SentAt(s.frame_sequence());
      const auto started = robot.TakeStart(s.command_id());
      if (sent && started) tally.r.end_to_end_ms.push_back(util::Milliseconds(*started - *sent));
      AddHops(s.timings(), tally.r);
    }
    if (rep.end_reason().find("step limit") == std::string::npos) {
      ++tally.r.errors;
      if (tally.r.error_samples.size() < 5) tally.r.error_samples.push_back(absl::StrCat(robot_id, ": ", rep.end_reason()));
    }
  }
}

// Frames the bench robots' streams have stored and dropped so far (ingest counts per stream,
// across runs).
std::pair<int64_t, int64_t> BenchStreamCounts(const StackAddresses& addr) {
  auto ingest = v1::IngestService::NewStub(services::MakeChannel(addr.ingest));
  v1::GetStatsRequest req;
  auto r = services::Call("ingest.GetStats", 5000, *ingest, &v1::IngestService::StubInterface::GetStats, req);
  int64_t stored = 0, dropped = 0;
  if (r.ok())
    for (const auto& s : r->streams())
      if (s.robot_id().rfind("bench-", 0) == 0) stored += s.stored(), dropped += s.dropped();
  return {stored, dropped};
}

absl::Status WaitConnected(const StackAddresses& addr, int robots) {
  auto gateway = v1::GatewayService::NewStub(services::MakeChannel(addr.gateway));
  int connected = 0;
  for (int tries = 0; tries < 150; ++tries) {
    v1::ListRobotsRequest req;
    auto r = services::Call("gateway.ListRobots", 2000, *gateway, &v1::GatewayService::StubInterface::ListRobots, req);
    connected = 0;
    if (r.ok())
      for (const auto& rb : r->robots())
        if (rb.connected() && rb.robot_id().rfind("bench-", 0) == 0) ++connected;
    if (connected >= robots) return absl::OkStatus();
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  return absl::DeadlineExceededError(
      absl::StrCat(connected, " of ", robots, " bench robots connected to the gateway at ", addr.gateway, " within 15 s"));
}

absl::StatusOr<DecideBenchResult> RunWholePath(const DecideBenchOptions& o, const BenchFrames& frames) {
  ASSIGN_OR_RETURN(std::vector<std::string> skills, LibrarySkills(o.addresses, o.task));
  std::vector<std::unique_ptr<simctl::BenchRobot>> robots;
  std::vector<std::unique_ptr<simctl::ControllerClient>> controllers;
  std::vector<std::thread> threads;
  for (int i = 0; i < o.robots; ++i) {
    const std::string id = absl::StrCat("bench-", i);
    robots.push_back(std::make_unique<simctl::BenchRobot>(simctl::BenchRobotOptions{
        .ingest_address = o.addresses.ingest, .robot_id = id, .task = o.task, .skills = skills,
        .frames = frames.wire, .hz = o.hz, .tag_frames = o.store_frames}));
    simctl::ControllerClientOptions co;
    co.gateway_address = o.addresses.gateway;
    co.robot_id = id;
    controllers.push_back(std::make_unique<simctl::ControllerClient>(co, robots.back().get()));
    robots.back()->StartCamera();
    threads.emplace_back([c = controllers.back().get()] { (void)c->Run(); });
  }
  Tally tally;
  absl::Status ready = WaitConnected(o.addresses, o.robots);
  const auto [stored_before, dropped_before] = BenchStreamCounts(o.addresses);
  const auto began = Clock::now();
  if (ready.ok()) {
    const auto until = began + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(o.duration_s));
    std::vector<std::thread> drivers;
    for (int i = 0; i < o.robots; ++i)
      drivers.emplace_back([&, i] { DriveRobot(o, absl::StrCat("bench-", i), *robots[i], until, tally); });
    for (auto& d : drivers) d.join();
  }
  tally.r.wall_s = util::Milliseconds(Clock::now() - began) / 1000.0;
  const auto [stored_after, dropped_after] = BenchStreamCounts(o.addresses);
  tally.r.frames_stored = stored_after - stored_before;
  tally.r.frames_dropped = dropped_after - dropped_before;
  for (auto& c : controllers) c->Stop();
  for (auto& t : threads) t.join();
  for (auto& r : robots) {
    r->Stop();
    tally.r.frames_sent += r->frames_sent();
    tally.r.ticks_missed += r->ticks_missed();
  }
  if (!ready.ok()) return ready;
  return std::move(tally.r);
}

absl::StatusOr<DecideBenchResult> RunPolicyOnly(const DecideBenchOptions& o, const BenchFrames& frames) {
  Tally tally;
  const auto began = Clock::now();
  const auto until = began + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(o.duration_s));
  const auto period = std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(1.0 / o.hz));
  std::vector<std::thread> robots;
  for (int i = 0; i < o.robots; ++i)
    robots.emplace_back([&, i] {
      auto policy = v1::PolicyService::NewStub(services::MakeChannel(o.addresses.policy));
      const std::string id = absl::StrCat("bench-", i);
      auto next = Clock::now() + period * i / o.robots;  // spread the robots over a period
      for (int step = 0; next < until; ++step) {
        std::this_thread::sleep_until(next);
        next += period;
        v1::PredictRequest req;
        req.set_task(o.task);
        *req.mutable_frame() = frames.prepared[step % frames.prepared.size()];
        req.mutable_frame()->set_robot_id(id);
        req.set_robot_id(id);
        req.set_episode_id(absl::StrCat("bench-policy-", i));
        req.set_step(step);
        const auto asked = Clock::now();
        auto r = services::Call("policy.Predict", 10000, *policy, &v1::PolicyService::StubInterface::Predict, req);
        const double ms = util::Milliseconds(Clock::now() - asked);
        if (!r.ok()) {
          tally.Error(absl::StrCat(id, ": ", r.status().message()));
          continue;
        }
        std::lock_guard<std::mutex> lock(tally.mu);
        ++tally.r.decisions;
        tally.r.end_to_end_ms.push_back(ms);
        AddHops(r->timings(), tally.r);
        if (Clock::now() > next + period) next = Clock::now();  // behind: no burst to catch up
      }
    });
  for (auto& t : robots) t.join();
  tally.r.wall_s = util::Milliseconds(Clock::now() - began) / 1000.0;
  return std::move(tally.r);
}

}  // namespace

double Quantile(std::vector<double> v, double q) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  const size_t rank = static_cast<size_t>(std::ceil(q * static_cast<double>(v.size())));
  return v[std::min(v.size() - 1, rank == 0 ? 0 : rank - 1)];
}

absl::Status CheckDecideBenchOptions(const DecideBenchOptions& o) {
  if (o.robots < 1 || o.robots > 256) return absl::InvalidArgumentError(absl::StrCat("--robots must be in 1..256, got ", o.robots));
  if (!(o.hz >= 0.1 && o.hz <= 100)) return absl::InvalidArgumentError(absl::StrCat("--hz must be in 0.1..100, got ", o.hz));
  if (!(o.duration_s >= 1 && o.duration_s <= 3600))
    return absl::InvalidArgumentError(absl::StrCat("--duration must be in 1..3600 seconds, got ", o.duration_s));
  if (o.episode_steps < 1 || o.episode_steps > 1000)
    return absl::InvalidArgumentError(absl::StrCat("--episode-steps must be in 1..1000, got ", o.episode_steps));
  for (const std::string& a : {o.addresses.gateway, o.addresses.ingest, o.addresses.policy, o.addresses.store})
    if (!services::IsLoopbackAddress(a))
      return absl::InvalidArgumentError(
          absl::StrCat("bench decide drives loopback stacks only; ", a, " is not a loopback address"));
  if (!o.policy_only && !o.addresses.tls_dir.empty())
    return absl::FailedPreconditionError(
        "bench decide's robots (bench-0, bench-1, ...) have no controller certificates: run it against a plaintext "
        "loopback stack (`ctree stack up` without --tls-dir), or use --policy-only");
  return simctl::ParseFrameEncoding(o.encoding).status();
}

absl::StatusOr<DecideBenchResult> RunDecideBench(const DecideBenchOptions& o) {
  RETURN_IF_ERROR(CheckDecideBenchOptions(o));
  ASSIGN_OR_RETURN(BenchFrames frames, RenderDecisionFrames(o.task, o.encoding));
  ASSIGN_OR_RETURN(DecideBenchResult r, o.policy_only ? RunPolicyOnly(o, frames) : RunWholePath(o, frames));
  r.robots = o.robots;
  r.hz = o.hz;
  return r;
}

}  // namespace concepttree::cli
