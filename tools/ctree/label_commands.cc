// ctree label --task T [--episode E] --endpoint URL --model M: concept labels from an
// OpenAI-compatible VLM through the labeler service (LabelerService.StartLabeling, then
// WatchLabeling with a progress bar), and the cost summary. The API key comes from
// OPENAI_API_KEY or --api-key-file FILE and goes to the labeler in the request only.
// Exits non-zero when any window is left unlabelled.
#include <cstdio>
#include <cstdlib>
#include <string>

#include "absl/strings/ascii.h"
#include "absl/strings/str_cat.h"
#include "common/util/csv.h"
#include "common/util/status_macros.h"
#include "concepttree/v1/labeler.grpc.pb.h"
#include "services/common/rpc.h"
#include "tools/ctree/client.h"
#include "tools/ctree/command.h"

namespace concepttree::cli {
namespace {

using services::Call;
using services::MakeChannel;

void Progress(const v1::LabelingJob& j) {
  const int total = j.windows_total();
  const int done = j.windows_labelled() + j.windows_failed();
  const double frac = total > 0 ? static_cast<double>(done) / total : 0;
  const int width = 30, filled = static_cast<int>(frac * width + 0.5);
  std::fprintf(stderr, "\rlabelling [%s%s] %d/%d windows  %d failed  %lld requests ", std::string(filled, '#').c_str(),
               std::string(width - filled, '.').c_str(), done, total, j.windows_failed(),
               static_cast<long long>(j.requests()));
  std::fflush(stderr);
}

void Summary(const v1::LabelingJob& j) {
  std::printf("labelling job %s: %s\n", j.job_id().c_str(),
              EnumLabel(v1::LabelingState_Name(j.state()), "LABELING_STATE_").c_str());
  std::printf("  windows: %d to ask, %d labelled (%d from the cache), %d failed; %d already had an answer\n",
              j.windows_total(), j.windows_labelled(), j.cache_hits(), j.windows_failed(), j.windows_already_labelled());
  std::printf("  cost: %lld requests, %lld prompt + %lld completion tokens, %.1f s of requests\n",
              static_cast<long long>(j.requests()), static_cast<long long>(j.prompt_tokens()),
              static_cast<long long>(j.completion_tokens()), j.latency_ms() / 1000);
  std::printf("  concept set v%d, prompt %s, model %s, annotator %s\n", j.concept_set_version(), j.prompt_version().c_str(),
              j.request().endpoint().model().c_str(), j.request().annotator().c_str());
  for (const v1::WindowFailure& f : j.failures())
    std::printf("  failed: episode %s step %d: %s\n", f.episode_id().c_str(), f.step(), f.reason().c_str());
}

// Long by design: a flat list of the command's flags, each checked where it is read.
absl::Status Label(Args& a) {
  ASSIGN_OR_RETURN(StackAddresses addr, AddressesFromFlags(a));
  const int dl = ClientDeadline(a);
  v1::StartLabelingRequest req;
  ASSIGN_OR_RETURN(std::string task, a.Required("task"));
  req.set_task(task);
  req.set_episode_id(a.Get("episode", ""));
  ASSIGN_OR_RETURN(std::string endpoint, a.Required("endpoint"));
  ASSIGN_OR_RETURN(std::string model, a.Required("model"));
  req.mutable_endpoint()->set_base_url(endpoint);
  req.mutable_endpoint()->set_model(model);
  ASSIGN_OR_RETURN(std::string key, ApiKeyFromFlags(a));
  req.mutable_endpoint()->set_api_key(key);
  ASSIGN_OR_RETURN(int timeout, a.Int("timeout-ms", 0));
  req.mutable_endpoint()->set_timeout_ms(timeout);
  req.set_annotator(a.Get("annotator", ""));
  ASSIGN_OR_RETURN(int concurrency, a.Int("concurrency", 0));
  req.set_concurrency(concurrency);
  ASSIGN_OR_RETURN(double rate, a.Double("rate", 0));
  req.set_requests_per_second(rate);
  ASSIGN_OR_RETURN(int budget, a.Int("max-requests", 0));
  req.set_max_requests(budget);
  req.set_skip_cache(a.Bool("no-cache"));
  RETURN_IF_ERROR(a.CheckAllUsed());
  auto stub = v1::LabelerService::NewStub(MakeChannel(addr.labeler));
  ASSIGN_OR_RETURN(v1::StartLabelingResponse started,
                   Call("labeler.StartLabeling", dl, *stub, &v1::LabelerService::StubInterface::StartLabeling, req));
  grpc::ClientContext ctx;
  services::SetDeadline(&ctx, 24 * 3600 * 1000);
  v1::WatchLabelingRequest wr;
  wr.set_job_id(started.job().job_id());
  auto reader = stub->WatchLabeling(&ctx, wr);
  v1::LabelingJob last = started.job();
  RETURN_IF_ERROR(services::ReadStream<v1::WatchLabelingResponse>("labeler.WatchLabeling", &ctx, reader.get(),
                                                                  [&](const v1::WatchLabelingResponse& item) {
                                                                    last = item.job();
                                                                    Progress(last);
                                                                    return true;
                                                                  }));
  std::fprintf(stderr, "\n");
  Summary(last);
  if (last.state() != v1::LABELING_STATE_SUCCEEDED)
    return absl::AbortedError(absl::StrCat("labelling job ", last.job_id(), " ",
                                           EnumLabel(v1::LabelingState_Name(last.state()), "LABELING_STATE_"),
                                           last.error().empty() ? "" : ": " + last.error()));
  return absl::OkStatus();
}

std::vector<Command> LabelCommands() {
  return {{"label", "",
           "concept labels for a task's windows from an OpenAI-compatible VLM (the labeler service)",
           "usage: ctree label --task T [--episode E] --endpoint URL --model M [--api-key-file FILE]\n"
           "                   [--annotator vlm] [--concurrency 4] [--rate 5] [--max-requests N] [--timeout-ms 60000]\n"
           "                   [--no-cache]\n"
           "  URL: the endpoint's base, e.g. https://api.openai.com/v1, http://127.0.0.1:11434/v1 (Ollama),\n"
           "  http://127.0.0.1:8000/v1 (vLLM). The key: OPENAI_API_KEY, or --api-key-file (never stored).\n"
           "  Windows that already have an answer are skipped, so a rerun resumes. Exit 1 when any\n"
           "  window is left unlabelled. Addresses as for `ctree train` (--data DIR, --labeler ADDR).\n",
           {"no-cache"},
           Label}};
}

}  // namespace

CT_REGISTER_COMMANDS(LabelCommands);

}  // namespace concepttree::cli
