// Internal to the experiment runner: one experiment seed of one task (SeedStudy) — the main
// ConceptTree with its depth ablation and interventions, perfect perception, the λ sweep, the
// concept-layer ablations and the linear heads — over a SeedRunner, which trains each concept
// layer once and fits trees and heads on it. Also the progress bar's work estimates.
#pragma once

#include <cstdint>
#include <map>
#include <string>
#include <utility>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "common/experiment/experiment.h"
#include "common/experiment/methods.h"
#include "common/experiment/progress.h"
#include "common/sim/task.h"

namespace concepttree::experiment::internal {

// Work estimates for the progress bar, in units of roughly 10 ms on one core.
int64_t TreeUnits(int64_t rows, int features);
// How many tree fits and concept layers one seed of one task needs.
int64_t SeedUnits(const sim::TaskSpec& t, const ExperimentOptions& o);

// Runs one seed of one task into its own part of the results (`part`, `acc`); the runner
// files the parts in seed order (seed_results.h). Not thread-safe; one per worker.
class SeedStudy {
 public:
  SeedStudy(const ExperimentOptions& o, const TaskData& data, const ConditionedInputs* inputs, int seed,
            ProgressBar* bar, ExperimentResults* part, ConceptAccuracyResult* acc);
  ~SeedStudy();
  absl::Status Run();

 private:
  class Runner;
  // The main layer's concept accuracy on the test decision frames and on its training labels.
  void ConceptAccuracy(const ConceptOutputs& main_c);
  // ConceptTree at every depth with and without history: CR, tree statistics, importance,
  // interventions, path-concept statistics.
  absl::Status MainTrees(const ConceptOutputs& main_c);
  // A tree on the training labels run on the true test concepts.
  absl::Status OraclePerception();
  // λ sweep (with history) over depths lambda_depth_min..max; λ = 0 is also "w/o skill loss".
  absl::Status LambdaSweep();
  // The other concept-layer recipe and the similarity target, with history.
  absl::Status LayerAblations();
  // ConceptSLC, VLG-CBM-style and Label-free-CBM-style, with and without history.
  absl::Status LinearHeads(const ConceptOutputs& main_c);

  MethodResult& Method(const std::string& name, bool history);
  SettingResult& Setting(const std::string& name);
  void PutSetting(const std::string& name, const TreeRun& t);

  const ExperimentOptions& o_;
  const TaskData& data_;
  const std::string task_;
  const int m_;
  const double lam_;
  const int md_;
  const int s_;
  const uint32_t seed_;
  ProgressBar* bar_;
  ExperimentResults* res_;
  ConceptAccuracyResult* acc_;
  std::vector<int> depths_, lambda_depths_;
  std::unique_ptr<Runner> runner_;
  Runner& run_;
};

}  // namespace concepttree::experiment::internal
