// `ctree bench decide`: simulated robots driven through a running stack on loopback, bounded
// in robots, rate and time; the figures issue 12 asks for (throughput, errors, per-hop and
// end-to-end percentiles).
//
// Whole path: each robot is a BenchRobot (services/sim_controller/bench_robot.h): its camera
// streams the decision frames of a simulated episode to ingest at --hz and its controller
// (the real ControllerClient) completes every skill at once; a driver thread runs autonomous
// episodes of --episode-steps steps back to back through the gateway. Every step's
// DecisionTimings come from the episode report; end to end is "frame written to the camera
// stream -> command started at the robot".
// Policy alone (--policy-only): each robot is a thread calling PolicyService.Predict at --hz
// with the preprocessed 256x256 raw frame (what the gateway sends), decisions stored.
//
// Thread-safety: one run at a time.
#pragma once

#include <map>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "tools/ctree/client.h"

namespace concepttree::cli {

struct DecideBenchOptions {
  StackAddresses addresses;
  std::string task = "heat-bread";
  int robots = 1;
  double hz = 10;
  double duration_s = 30;
  std::string encoding = "raw";  // the camera's wire encoding: raw, jpeg or png
  int episode_steps = 20;
  bool store_frames = true;  // frames carry the episode id (stored; decisions link to them)
  bool policy_only = false;
};

struct DecideBenchResult {
  int robots = 0;
  double hz = 0, wall_s = 0;
  int64_t episodes = 0, decisions = 0, errors = 0, frames_sent = 0, ticks_missed = 0;
  // Whole path: what ingest's streams of the bench robots stored and dropped during the run.
  int64_t frames_stored = 0, frames_dropped = 0;
  std::vector<std::string> error_samples;      // the first few, verbatim
  std::vector<double> end_to_end_ms;           // per decision
  std::map<std::string, std::vector<double>> hop_ms;  // hop name -> per decision
};

absl::Status CheckDecideBenchOptions(const DecideBenchOptions& o);
absl::StatusOr<DecideBenchResult> RunDecideBench(const DecideBenchOptions& o);

// The q-quantile (nearest rank) of `v`; 0 for an empty one.
double Quantile(std::vector<double> v, double q);

}  // namespace concepttree::cli
