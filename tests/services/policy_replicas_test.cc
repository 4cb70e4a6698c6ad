// Two policy replicas on one store, as behind a Kubernetes Service: a model activated through
// one of them (the trainer's ReloadTree reaches only the replica its channel picked) is served
// by the other within its --model_refresh_ms, and its log says so. With the refresh off, the
// other replica keeps the model it had (what happened before the refresh existed).
#include <chrono>
#include <fstream>
#include <iterator>
#include <memory>
#include <random>
#include <string>
#include <thread>

#include "common/pipeline/concept_tree.h"
#include "concepttree/v1/policy.grpc.pb.h"
#include "concepttree/v1/store.grpc.pb.h"
#include "gtest/gtest.h"
#include "services/common/rpc.h"
#include "tests/services/local_stack.h"
#include "tests/services/service_process.h"

namespace concepttree {
namespace {

const std::vector<std::string> kConcepts = {"door_open", "bread_inside"};

// A small ConceptTree model of task "toy" (concept layer on 8-d features, tree on 2 concepts);
// `seed` makes two different ones.
v1::ModelFile ToyModel(int seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> noise(0, 0.1);
  const std::vector<std::pair<std::vector<int>, std::string>> steps = {
      {{0, 0}, "open(microwave)"}, {{1, 0}, "move(bread, microwave)"}, {{1, 1}, "close(microwave)"}};
  std::vector<pipeline::EpisodeData> eps;
  for (int e = 0; e < 2; ++e) {
    pipeline::EpisodeData ep;
    ep.episode_id = "train-" + std::to_string(e);
    for (const auto& [truth, skill] : steps) {
      pipeline::WindowData w;
      w.skill = skill;
      w.features.resize(5, 8);
      w.labels.resize(5, 2);
      for (int f = 0; f < 5; ++f) {
        for (int k = 0; k < 2; ++k) w.labels(f, k) = truth[k];
        for (int i = 0; i < 8; ++i) w.features(f, i) = truth[i % 2] + noise(rng);
      }
      ep.windows.push_back(std::move(w));
    }
    eps.push_back(std::move(ep));
  }
  pipeline::TrainOptions opt;
  opt.steps = 50;
  v1::EncoderInfo enc;
  enc.set_id("test");
  enc.set_version("1");
  enc.set_dim(8);
  auto mf = pipeline::TrainConceptTree(eps, kConcepts, "toy", enc, opt);
  EXPECT_TRUE(mf.ok()) << mf.status();
  return mf.ok() ? *mf : v1::ModelFile();
}

std::string PutActive(v1::StoreService::Stub& store, const v1::ModelFile& model) {
  v1::PutModelRequest req;
  req.mutable_info()->set_task("toy");
  *req.mutable_model() = model;
  req.set_activate(true);
  v1::PutModelResponse out;
  grpc::ClientContext ctx;
  services::SetDeadline(&ctx, 10000);
  const grpc::Status s = store.PutModel(&ctx, req, &out);
  EXPECT_TRUE(s.ok()) << s.error_message();
  return out.model().model_version();
}

// The model version a replica decides with (a dry run: nothing stored).
std::string ServedVersion(const std::string& policy) {
  auto stub = v1::PolicyService::NewStub(services::MakeChannel(policy));
  v1::PredictRequest req;
  req.set_task("toy");
  req.set_dry_run(true);
  for (size_t k = 0; k < kConcepts.size(); ++k) {
    req.mutable_concepts()->add_names(kConcepts[k]);
    req.mutable_concepts()->add_values(0.0);
  }
  v1::PredictResponse out;
  grpc::ClientContext ctx;
  services::SetDeadline(&ctx, 5000);
  const grpc::Status s = stub->Predict(&ctx, req, &out);
  EXPECT_TRUE(s.ok()) << s.error_message();
  return out.decision().model_version();
}

void Reload(const std::string& policy) {
  auto stub = v1::PolicyService::NewStub(services::MakeChannel(policy));
  v1::ReloadTreeRequest req;
  req.set_task("toy");
  v1::ReloadTreeResponse out;
  grpc::ClientContext ctx;
  services::SetDeadline(&ctx, 5000);
  const grpc::Status s = stub->ReloadTree(&ctx, req, &out);
  EXPECT_TRUE(s.ok()) << s.error_message();
}

// A second policy replica on the stack's store.
std::unique_ptr<testing::SpawnedService> StartReplica(const testing::LocalStack& stack, int refresh_ms) {
  return std::make_unique<testing::SpawnedService>(
      std::vector<std::string>{testing::BinaryDir() + "/policy_service", "--listen", "127.0.0.1:0", "--insecure",
                               "--store", stack.Address("store"), "--model_refresh_ms", std::to_string(refresh_ms)},
      stack.data_dir() + "/policy-replica-" + std::to_string(refresh_ms) + ".log");
}

TEST(PolicyReplicas, AModelActivatedThroughOneReplicaReachesTheOther) {
  auto stack = testing::LocalStack::Start({"store", "policy"});
  ASSERT_TRUE(stack.ok()) << stack.status();
  auto store = v1::StoreService::NewStub(services::MakeChannel((*stack)->Address("store")));
  const std::string first = PutActive(*store, ToyModel(1));
  const auto refreshing_replica = StartReplica(**stack, 200), frozen_replica = StartReplica(**stack, 0);
  const testing::SpawnedService& refreshing = *refreshing_replica;
  const testing::SpawnedService& frozen = *frozen_replica;
  ASSERT_FALSE(refreshing.address.empty()) << "a policy replica did not start; see " << refreshing.log;
  ASSERT_FALSE(frozen.address.empty()) << "a policy replica did not start; see " << frozen.log;
  const std::string a = (*stack)->Address("policy");
  ASSERT_EQ(ServedVersion(a), first);
  ASSERT_EQ(ServedVersion(refreshing.address), first);
  ASSERT_EQ(ServedVersion(frozen.address), first);

  const std::string second = PutActive(*store, ToyModel(2));
  ASSERT_NE(second, first);
  Reload(a);  // what the trainer's activation does: one call, one replica
  EXPECT_EQ(ServedVersion(a), second);
  std::string seen;
  for (int i = 0; i < 50 && seen != second; ++i) {  // bounded: 5 s against a 0.2 s period
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
    seen = ServedVersion(refreshing.address);
  }
  EXPECT_EQ(seen, second) << "the replica that was not called did not follow the activation";
  std::ifstream in(refreshing.log);
  const std::string log((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  EXPECT_NE(log.find("\"event\":\"active_model_refreshed\",\"model\":\"toy: " + first + " -> " + second + "\""),
            std::string::npos)
      << log;
  EXPECT_EQ(ServedVersion(frozen.address), first) << "--model_refresh_ms 0: only a reload call swaps the model";
}

}  // namespace
}  // namespace concepttree
