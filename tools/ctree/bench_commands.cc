// ctree bench decide — robots through the running stack (tools/ctree/bench_decide.h).
#include <cstdio>
#include <fstream>

#include "absl/strings/str_cat.h"
#include "common/util/status_macros.h"
#include "nlohmann/json.hpp"
#include "tools/ctree/bench_decide.h"
#include "tools/ctree/command.h"

namespace concepttree::cli {
namespace {

nlohmann::ordered_json Percentiles(const std::vector<double>& v) {
  return {{"n", v.size()}, {"p50", Quantile(v, 0.5)}, {"p99", Quantile(v, 0.99)}, {"max", Quantile(v, 1.0)}};
}

nlohmann::ordered_json ToJson(const DecideBenchOptions& o, const DecideBenchResult& r) {
  nlohmann::ordered_json hops = nlohmann::ordered_json::object();
  for (const auto& [name, v] : r.hop_ms) hops[name] = Percentiles(v);
  return {{"path", o.policy_only ? "policy" : "whole"},
          {"task", o.task},
          {"robots", r.robots},
          {"hz", r.hz},
          {"encoding", o.encoding},
          {"store_frames", o.store_frames},
          {"wall_s", r.wall_s},
          {"episodes", r.episodes},
          {"decisions", r.decisions},
          {"decisions_per_s", r.wall_s > 0 ? static_cast<double>(r.decisions) / r.wall_s : 0.0},
          {"errors", r.errors},
          {"error_samples", r.error_samples},
          {"frames_sent", r.frames_sent},
          {"ticks_missed", r.ticks_missed},
          {"frames_stored", r.frames_stored},
          {"frames_dropped", r.frames_dropped},
          {"end_to_end_ms", Percentiles(r.end_to_end_ms)},
          {"hops_ms", hops}};
}

void Print(const DecideBenchOptions& o, const DecideBenchResult& r) {
  if (o.policy_only)
    std::printf("bench decide: %d robots at %g Hz for %.1f s against PolicyService.Predict alone (256x256 raw frames, "
                "decisions stored), task %s\n", r.robots, r.hz, r.wall_s, o.task.c_str());
  else
    std::printf("bench decide: %d robots at %g Hz for %.1f s through the whole path (camera %s -> ingest -> gateway -> "
                "policy -> controller%s), task %s\n", r.robots, r.hz, r.wall_s, o.encoding.c_str(),
                o.store_frames ? ", frames stored" : "", o.task.c_str());
  std::printf("episodes %lld   decisions %lld (%.1f/s)   errors %lld", static_cast<long long>(r.episodes),
              static_cast<long long>(r.decisions), r.wall_s > 0 ? static_cast<double>(r.decisions) / r.wall_s : 0.0,
              static_cast<long long>(r.errors));
  if (!o.policy_only)
    std::printf("   frames sent %lld (stored %lld, dropped %lld)   camera ticks missed %lld",
                static_cast<long long>(r.frames_sent), static_cast<long long>(r.frames_stored),
                static_cast<long long>(r.frames_dropped), static_cast<long long>(r.ticks_missed));
  std::printf("\n%s: p50 %.2f ms   p99 %.2f ms   max %.2f ms\n",
              o.policy_only ? "Predict round trip" : "end to end (frame written -> command at the robot)",
              Quantile(r.end_to_end_ms, 0.5), Quantile(r.end_to_end_ms, 0.99), Quantile(r.end_to_end_ms, 1.0));
  std::printf("%-34s %9s %9s %9s\n", "hop (ms)", "p50", "p99", "max");
  for (const auto& [name, v] : r.hop_ms)
    std::printf("%-34s %9.2f %9.2f %9.2f\n", name.c_str(), Quantile(v, 0.5), Quantile(v, 0.99), Quantile(v, 1.0));
  for (const auto& e : r.error_samples) std::printf("error: %s\n", e.c_str());
}

absl::Status Decide(Args& a) {
  DecideBenchOptions o;
  ASSIGN_OR_RETURN(o.addresses, AddressesFromFlags(a));
  o.task = a.Get("task", o.task);
  ASSIGN_OR_RETURN(o.robots, a.Int("robots", o.robots));
  ASSIGN_OR_RETURN(o.hz, a.Double("hz", o.hz));
  ASSIGN_OR_RETURN(o.duration_s, a.Double("duration", o.duration_s));
  ASSIGN_OR_RETURN(o.episode_steps, a.Int("episode-steps", o.episode_steps));
  o.encoding = a.Get("encoding", o.encoding);
  o.store_frames = !a.Bool("no-store-frames");
  o.policy_only = a.Bool("policy-only");
  const std::string json_out = a.Get("json", "");
  RETURN_IF_ERROR(a.CheckAllUsed());
  RETURN_IF_ERROR(CheckDecideBenchOptions(o));
  ASSIGN_OR_RETURN(DecideBenchResult r, RunDecideBench(o));
  Print(o, r);
  if (!json_out.empty()) {
    std::ofstream f(json_out);
    f << ToJson(o, r).dump(2) << "\n";
    if (!f) return absl::InternalError(absl::StrCat("cannot write ", json_out));
  }
  return r.decisions > 0 ? absl::OkStatus()
                         : absl::UnavailableError("no decision was made (is a model active for the task?)");
}

std::vector<Command> BenchCommands() {
  return {
      {"bench", "decide", "simulated robots through the running stack: throughput, errors, per-hop percentiles",
       "usage: ctree bench decide [--robots 1] [--hz 10] [--duration 30] [--task heat-bread] [--encoding raw|jpeg|png]\n"
       "                          [--episode-steps 20] [--no-store-frames] [--policy-only] [--json FILE] [--data DIR]\n"
       "  Loopback stacks only, plaintext (robots bench-0.. have no certificates). Each robot streams the\n"
       "  decision frames of a simulated episode to ingest at --hz and completes every skill at once, so the\n"
       "  stack decides on every frame; autonomous episodes of --episode-steps steps run back to back for\n"
       "  --duration seconds. Prints decisions/s, errors, end to end (frame written -> command at the robot)\n"
       "  and every hop's p50/p99/max (DecisionTimings). --no-store-frames: frames carry no episode id, so\n"
       "  ingest keeps them as the latest frame only. --policy-only: each robot calls PolicyService.Predict\n"
       "  at --hz with the 256x256 raw frame instead (the policy service alone). Needs an active model.\n",
       {"no-store-frames", "policy-only"}, Decide},
  };
}

}  // namespace

CT_REGISTER_COMMANDS(BenchCommands);

}  // namespace concepttree::cli
