// The policy service's request handling on arbitrary bytes: the first byte picks one of its
// RPCs, the rest is its request on the wire, handed to PolicyServiceImpl's handler in-process.
// The engine holds a small trained model (three concepts, Heat-Bread's skills in miniature)
// for task "toy" and keeps its decisions in memory, so Explain, Intervene and Diagnose meet
// the decisions earlier inputs made. Beyond ASan / UBSan findings, INTERNAL, UNKNOWN or
// DATA_LOSS to a request that parsed is a finding (abort).
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>

#include <functional>
#include <map>
#include <mutex>
#include <random>
#include <string>
#include <vector>

#include "common/pipeline/concept_tree.h"
#include "services/policy/policy_service.h"
#include "tests/fuzz/request_fuzzing.h"
#include "tests/fuzz/toy_model_source.h"

namespace {

namespace v1 = concepttree::v1;
namespace pipeline = concepttree::pipeline;
namespace fuzzing = concepttree::fuzzing;
using concepttree::services::PolicyServiceImpl;

// The toy task: each step's concepts and skill (steps 2 and 4 look alike and need history).
const std::vector<std::string> kConcepts = {"door_open", "bread_inside", "bread_on_plate"};
const std::vector<std::pair<std::vector<int>, std::string>> kSteps = {
    {{0, 0, 0}, "open(microwave)"}, {{1, 0, 0}, "move(bread, microwave)"}, {{1, 1, 0}, "close(microwave)"},
    {{0, 1, 0}, "open(microwave)"}, {{1, 1, 0}, "move(bread, plate)"},     {{1, 0, 1}, "close(microwave)"},
};

absl::StatusOr<v1::ModelFile> TrainToyModel() {
  std::mt19937_64 rng(7);
  std::normal_distribution<double> noise(0, 0.1);
  std::vector<pipeline::EpisodeData> eps(2);
  for (size_t e = 0; e < eps.size(); ++e) {
    eps[e].episode_id = "train-" + std::to_string(e);
    for (const auto& [truth, skill] : kSteps) {
      pipeline::WindowData w;
      w.skill = skill;
      w.features.resize(4, 3);
      w.labels.resize(4, 3);
      for (int f = 0; f < 4; ++f)
        for (int k = 0; k < 3; ++k) w.labels(f, k) = truth[k], w.features(f, k) = truth[k] + noise(rng);
      eps[e].windows.push_back(std::move(w));
    }
  }
  pipeline::TrainOptions opt;
  opt.steps = 200;
  opt.history = true;
  v1::EncoderInfo enc;
  enc.set_id("toy");
  enc.set_version("1");
  enc.set_dim(3);
  return pipeline::TrainConceptTree(eps, kConcepts, "toy", enc, opt);
}

// Decisions and interventions in memory, as the store would keep them.
struct Memory {
  std::mutex mu;
  std::map<std::string, v1::Decision> decisions;
};

PolicyServiceImpl& Service() {
  static PolicyServiceImpl* impl = [] {
    static fuzzing::ToyModelSource source("fuzz_policy_requests", TrainToyModel());
    static Memory memory;
    static concepttree::services::PolicyBackend backend;
    backend.models = &source;
    backend.infer = [](const v1::Frame&, const std::string&, const std::string&) -> absl::StatusOr<v1::InferResponse> {
      v1::InferResponse r;
      for (const std::string& name : kConcepts) r.mutable_concepts()->add_names(name), r.mutable_concepts()->add_values(0.5);
      return r;
    };
    backend.put_decision = [](const v1::Decision& d) {
      std::lock_guard<std::mutex> lock(memory.mu);
      if (memory.decisions.size() < 1000) memory.decisions[d.decision_id()] = d;
      return absl::OkStatus();
    };
    backend.get_decision = [](const std::string& id) -> absl::StatusOr<v1::Decision> {
      std::lock_guard<std::mutex> lock(memory.mu);
      auto it = memory.decisions.find(id);
      if (it == memory.decisions.end()) return absl::NotFoundError("decision '" + id + "' not found");
      return it->second;
    };
    backend.put_intervention = [](const v1::Intervention&) { return absl::OkStatus(); };
    static concepttree::services::PolicyEngine engine(backend);
    return new PolicyServiceImpl(&engine);
  }();
  return *impl;
}

#define CT_UNARY(Method) CT_FUZZ_UNARY(Service(), Method)

// The first input byte modulo their count picks one (seeds name the index).
const std::vector<fuzzing::Handler>& Handlers() {
  static const std::vector<fuzzing::Handler> h = {CT_UNARY(Predict),  CT_UNARY(Explain),      CT_UNARY(Intervene),
                                         CT_UNARY(Diagnose), CT_UNARY(Export),       CT_UNARY(ResetEpisode),
                                         CT_UNARY(ReloadTree)};
  return h;
}

}  // namespace

CT_FUZZ_REQUEST_ENTRY("fuzz_policy_requests", Handlers)
