// What the concept and policy request fuzzers share: a ModelSource that serves one trained
// model as task "toy", version "toy-1", and refuses every other task or version with NOT_FOUND.
//
//   static ToyModelSource source(TrainToyModel());   // a v1::ModelFile, or the fuzzer aborts
#pragma once

#include <cstdio>
#include <cstdlib>
#include <string>
#include <utility>

#include "absl/status/statusor.h"
#include "services/common/model_source.h"

namespace concepttree::fuzzing {

class ToyModelSource : public services::ModelSource {
 public:
  // `fuzzer` names the target in the message when the model could not be trained.
  ToyModelSource(const char* fuzzer, absl::StatusOr<v1::ModelFile> model) {
    if (!model.ok()) {
      std::fprintf(stderr, "%s: %s\n", fuzzer, std::string(model.status().message()).c_str());
      std::abort();
    }
    model_.mutable_info()->set_model_version("toy-1");
    model_.mutable_info()->set_task("toy");
    *model_.mutable_model() = *std::move(model);
  }
  absl::StatusOr<v1::GetModelResponse> Fetch(const std::string& task, const std::string& version) override {
    if (task != "toy" && !task.empty()) return absl::NotFoundError("no model for task '" + task + "'");
    if (!version.empty() && version != "toy-1") return absl::NotFoundError("no model '" + version + "'");
    return model_;
  }

 private:
  v1::GetModelResponse model_;
};

}  // namespace concepttree::fuzzing
