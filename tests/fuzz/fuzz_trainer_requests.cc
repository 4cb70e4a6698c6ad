// The trainer service's request handling on arbitrary bytes: the first byte picks one of its
// unary RPCs (StartTraining, CancelJob, GetJob, DeployModel; WatchJob streams and needs a
// server writer, so it is left to the service tests), the rest is its request on the wire,
// handed to TrainerServiceImpl's handler in-process. The engine's store is in memory: task "toy"
// has a concept set, a skill library and one training episode without frames, so a job that
// passes validation starts, fails to load and ends; the queue's bound answers a burst. Beyond
// ASan / UBSan findings, INTERNAL, UNKNOWN or DATA_LOSS to a request that parsed is a finding.
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "services/trainer/trainer_service.h"
#include "tests/fuzz/request_fuzzing.h"

namespace {

namespace v1 = concepttree::v1;
namespace fuzzing = concepttree::fuzzing;
using concepttree::services::TrainerServiceImpl;

concepttree::services::TrainerBackend ToyStore() {
  concepttree::services::TrainerBackend b;
  auto known = [](const std::string& task) -> absl::Status {
    return task == "toy" ? absl::OkStatus() : absl::NotFoundError("task '" + task + "' is not in the store");
  };
  b.get_concept_set = [known](const std::string& task) -> absl::StatusOr<v1::ConceptSet> {
    if (auto s = known(task); !s.ok()) return s;
    v1::ConceptSet set;
    set.set_task("toy");
    set.set_version(1);
    set.set_frozen(true);
    for (const char* name : {"door_open", "bread_inside"}) set.add_concepts()->set_name(name);
    return set;
  };
  b.get_skill_library = [known](const std::string& task) -> absl::StatusOr<v1::SkillLibrary> {
    if (auto s = known(task); !s.ok()) return s;
    v1::SkillLibrary lib;
    lib.set_task("toy");
    for (const char* name : {"open(microwave)", "close(microwave)"}) lib.add_skills()->set_name(name);
    return lib;
  };
  b.list_episodes = [known](const std::string& task, const std::string&) -> absl::StatusOr<std::vector<v1::Episode>> {
    if (auto s = known(task); !s.ok()) return s;
    v1::Episode e;
    e.set_episode_id("toy-0");
    e.set_task("toy");
    e.set_split("train");
    return std::vector<v1::Episode>{e};
  };
  b.get_episode = [](const std::string& id) -> absl::StatusOr<v1::Episode> {
    if (id != "toy-0") return absl::NotFoundError("episode '" + id + "' not found");
    v1::Episode e;
    e.set_episode_id(id);
    e.set_task("toy");
    return e;
  };
  b.list_frames = [](const std::string&) -> absl::StatusOr<std::vector<v1::Frame>> { return std::vector<v1::Frame>{}; };
  b.list_labels = [](const std::string&, const std::string&) -> absl::StatusOr<std::vector<v1::Label>> {
    return std::vector<v1::Label>{};
  };
  b.get_features = [](const v1::GetFeaturesRequest&) -> absl::StatusOr<v1::GetFeaturesResponse> {
    return v1::GetFeaturesResponse{};
  };
  b.put_features = [](const v1::PutFeaturesRequest&) { return absl::OkStatus(); };
  b.put_model = [](const v1::PutModelRequest&) -> absl::StatusOr<v1::ModelInfo> {
    return absl::FailedPreconditionError("the fuzzer's store registers no models");
  };
  b.activate = [](const std::string& version) -> absl::StatusOr<v1::ModelInfo> {
    return absl::NotFoundError("model '" + version + "' not found");
  };
  return b;
}

TrainerServiceImpl& Service() {
  static TrainerServiceImpl* impl = [] {
    static concepttree::services::TrainerEngine engine(ToyStore());
    return new TrainerServiceImpl(&engine);
  }();
  return *impl;
}

#define CT_UNARY(Method) CT_FUZZ_UNARY(Service(), Method)

// The first input byte modulo their count picks one (seeds name the index).
const std::vector<fuzzing::Handler>& Handlers() {
  static const std::vector<fuzzing::Handler> h = {CT_UNARY(StartTraining), CT_UNARY(CancelJob), CT_UNARY(GetJob),
                                                  CT_UNARY(DeployModel)};
  return h;
}

}  // namespace

CT_FUZZ_REQUEST_ENTRY("fuzz_trainer_requests", Handlers)
