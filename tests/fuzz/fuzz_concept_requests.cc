// The concept service's request handling on arbitrary bytes: the first byte picks one of its
// RPCs, the rest is its request on the wire, handed to ConceptServiceImpl's handler in-process.
// The engine serves task "toy" with the embedded classic encoder and a concept layer trained on
// random features (three concepts), so an Infer with a decodable image runs the whole path:
// decode, crop and resize, encode, concept layer. Stored frames (frame_id without an image)
// are asked of a store at an address nothing listens on (UNAVAILABLE, a precise status). Beyond
// ASan / UBSan findings, INTERNAL, UNKNOWN or DATA_LOSS to a request that parsed is a finding.
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <random>
#include <string>
#include <vector>

#include "common/encoder/encoder.h"
#include "common/pipeline/concept_tree.h"
#include "services/common/server.h"
#include "services/concept/concept_service.h"
#include "tests/fuzz/request_fuzzing.h"
#include "tests/fuzz/toy_model_source.h"

namespace {

namespace v1 = concepttree::v1;
namespace pipeline = concepttree::pipeline;
namespace fuzzing = concepttree::fuzzing;
using concepttree::services::ConceptServiceImpl;

absl::StatusOr<v1::ModelFile> TrainToyModel() {
  auto enc = concepttree::encoder::CreateEncoder(concepttree::encoder::EncoderSpec{});
  if (!enc.ok()) std::abort();
  const int dim = (*enc)->dim();
  std::mt19937_64 rng(3);
  std::normal_distribution<double> g(0, 1);
  const std::vector<std::pair<std::vector<int>, std::string>> steps = {
      {{0, 0, 0}, "open(microwave)"}, {{1, 0, 0}, "move(bread, microwave)"}, {{1, 1, 0}, "close(microwave)"}};
  std::vector<pipeline::EpisodeData> eps(2);
  for (size_t e = 0; e < eps.size(); ++e) {
    eps[e].episode_id = "train-" + std::to_string(e);
    for (const auto& [truth, skill] : steps) {
      pipeline::WindowData w;
      w.skill = skill;
      w.features.resize(3, dim);
      w.labels.resize(3, 3);
      for (int f = 0; f < 3; ++f) {
        for (int k = 0; k < 3; ++k) w.labels(f, k) = truth[k];
        for (int i = 0; i < dim; ++i) w.features(f, i) = g(rng) + truth[i % 3];
      }
      eps[e].windows.push_back(std::move(w));
    }
  }
  pipeline::TrainOptions opt;
  opt.steps = 30;
  v1::EncoderInfo info;
  info.set_id((*enc)->id());
  info.set_version((*enc)->version());
  info.set_dim(dim);
  return pipeline::TrainConceptTree(eps, {"door_open", "bread_inside", "bread_on_plate"}, "toy", info, opt);
}

ConceptServiceImpl& Service() {
  static ConceptServiceImpl* impl = [] {
    static fuzzing::ToyModelSource source("fuzz_concept_requests", TrainToyModel());
    static concepttree::services::ConceptEngine engine(&source);
    // Nothing listens on port 1: a stored frame's lookup fails fast with UNAVAILABLE.
    auto store = v1::StoreService::NewStub(concepttree::services::MakeChannel("127.0.0.1:1"));
    return new ConceptServiceImpl(&engine, std::move(store), 200);
  }();
  return *impl;
}

#define CT_UNARY(Method) CT_FUZZ_UNARY(Service(), Method)

// The first input byte modulo their count picks one (seeds name the index).
const std::vector<fuzzing::Handler>& Handlers() {
  static const std::vector<fuzzing::Handler> h = {CT_UNARY(Infer), CT_UNARY(InferBatch), CT_UNARY(GetLoadedModel),
                                                  CT_UNARY(ReloadModel)};
  return h;
}

}  // namespace

CT_FUZZ_REQUEST_ENTRY("fuzz_concept_requests", Handlers)
