// ctree as the services' client: store import, train, models, predict, audit,
// explain, intervene, diagnose. Service errors reach the user as one readable line.
#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_split.h"
#include "common/sim/task.h"
#include "common/sim/task_proto.h"
#include "common/tree/export.h"
#include "common/util/csv.h"
#include "common/util/status_macros.h"
#include "concepttree/v1/policy.grpc.pb.h"
#include "concepttree/v1/store.grpc.pb.h"
#include "concepttree/v1/trainer.grpc.pb.h"
#include "services/common/rpc.h"
#include "tools/ctree/client.h"
#include "tools/ctree/command.h"

namespace concepttree::cli {
namespace {

using services::MakeChannel;
using services::Call;

std::string Path(const v1::DecisionPath& p) {
  std::string s;
  for (const auto& st : p.steps())
    absl::StrAppend(&s, absl::StrFormat("  node %3d  %-34s = %.4f %s %.4f -> %s\n", st.node(),
                                        (st.copy() == v1::CONCEPT_COPY_HISTORY ? "prev " : "") + st.concept_name(),
                                        st.value(), st.branch() == v1::BRANCH_LEFT ? "<=" : "> ", st.threshold(),
                                        st.branch() == v1::BRANCH_LEFT ? "false" : "true"));
  absl::StrAppend(&s, absl::StrFormat("  leaf %3d\n", p.leaf()));
  return s;
}

void PrintDecision(const v1::Decision& d) {
  std::printf("decision %s\n  skill %s   model %s   episode %s   step %d   min margin %.4f\n", d.decision_id().c_str(),
              d.skill().c_str(), d.model_version().c_str(), d.episode_id().empty() ? "-" : d.episode_id().c_str(),
              d.step(), d.min_margin());
  if (!d.expected_skill().empty()) std::printf("  expected %s\n", d.expected_skill().c_str());
  std::fputs(Path(d.path()).c_str(), stdout);
}

absl::Status StoreImport(Args& a) {
  ASSIGN_OR_RETURN(StackAddresses addr, AddressesFromFlags(a));
  const int dl = ClientDeadline(a);
  const std::string episode_id = a.Get("episode-id", "");
  const std::string robot = a.Get("robot", "");
  RETURN_IF_ERROR(a.CheckAllUsed());
  if (a.positional().empty()) return absl::InvalidArgumentError("give the episode directory: ctree store import DIR");
  auto stub = v1::StoreService::NewStub(MakeChannel(addr.store));
  for (const auto& dir : a.positional()) {
    std::error_code ec;
    const std::string abs = std::filesystem::absolute(dir, ec).string();
    v1::ImportEpisodeRequest req;
    req.set_path(abs);
    req.set_episode_id(a.positional().size() == 1 ? episode_id : "");
    req.set_robot_id(robot);
    ASSIGN_OR_RETURN(v1::ImportEpisodeResponse r, Call("store.ImportEpisode", dl, *stub, &v1::StoreService::StubInterface::ImportEpisode, req));
    const v1::Episode& e = r.episode();
    std::printf("imported %s: task %s, split %s, %d steps, %lld frames\n", e.episode_id().c_str(), e.task().c_str(),
                e.split().c_str(), e.steps_size(), static_cast<long long>(e.num_frames()));
  }
  return absl::OkStatus();
}

// A consistent copy of the store's database, streamed to FILE (written to FILE.tmp, fsync'ed,
// renamed): restore by putting it in place of the store's --db file with the store stopped.
absl::Status StoreBackup(Args& a) {
  ASSIGN_OR_RETURN(StackAddresses addr, AddressesFromFlags(a));
  const int dl = std::max(ClientDeadline(a), 600000);
  ASSIGN_OR_RETURN(const std::string out, a.Required("out"));
  RETURN_IF_ERROR(a.CheckAllUsed());
  const std::string tmp = out + ".tmp";
  std::ofstream file(tmp, std::ios::binary | std::ios::trunc);
  if (!file) return absl::PermissionDeniedError(absl::StrCat("cannot write '", tmp, "'"));
  auto stub = v1::StoreService::NewStub(MakeChannel(addr.store));
  grpc::ClientContext ctx;
  services::SetDeadline(&ctx, dl);
  auto reader = stub->Backup(&ctx, v1::BackupRequest());
  int64_t written = 0, total = 0;
  const absl::Status read = services::ReadStream<v1::BackupResponse>("store.Backup", &ctx, reader.get(),
                                                                  [&](const v1::BackupResponse& c) {
                                                                    file.write(c.data().data(),
                                                                               static_cast<std::streamsize>(c.data().size()));
                                                                    written += static_cast<int64_t>(c.data().size());
                                                                    total = c.total_bytes();
                                                                    return static_cast<bool>(file);
                                                                  });
  file.close();
  if (read.ok() && (!file || written != total || total == 0)) {
    std::remove(tmp.c_str());
    return absl::DataLossError(absl::StrCat("backup incomplete: ", written, " of ", total, " bytes written to '", tmp,
                                            "'"));
  }
  if (!read.ok()) {
    std::remove(tmp.c_str());
    return read;
  }
  RETURN_IF_ERROR(util::CommitFileDurably(tmp, out));
  std::printf("backup of the store (%lld bytes) written to %s; frame files are not part of it\n",
              static_cast<long long>(written), out.c_str());
  return absl::OkStatus();
}

// Registers a simulated task's concept set (frozen, as the paper's reviewed sets) and skill
// library, so that episodes recorded through the gateway can be stored and trained on.
// Idempotent: what the store already has is kept.
absl::Status StoreInitTask(Args& a) {
  ASSIGN_OR_RETURN(StackAddresses addr, AddressesFromFlags(a));
  const int dl = ClientDeadline(a);
  ASSIGN_OR_RETURN(std::string task, a.Required("task"));
  RETURN_IF_ERROR(a.CheckAllUsed());
  ASSIGN_OR_RETURN(const sim::TaskSpec* spec, sim::FindTask(task));
  auto stub = v1::StoreService::NewStub(MakeChannel(addr.store));
  v1::GetConceptSetRequest ref;
  ref.set_task(spec->id);
  auto have_set = Call("store.GetConceptSet", dl, *stub, &v1::StoreService::StubInterface::GetConceptSet, ref);
  if (have_set.ok()) {
    std::printf("task %s: concept set v%d already stored (%d concepts)\n", spec->id.c_str(),
                have_set->concept_set().version(), have_set->concept_set().concepts_size());
  } else if (have_set.status().code() == absl::StatusCode::kNotFound) {
    v1::PutConceptSetRequest put;
    put.mutable_concept_set()->set_task(spec->id);
    for (const std::string& name : spec->concepts) put.mutable_concept_set()->add_concepts()->set_name(name);
    ASSIGN_OR_RETURN(v1::PutConceptSetResponse stored,
                     Call("store.PutConceptSet", dl, *stub, &v1::StoreService::StubInterface::PutConceptSet, put));
    v1::FreezeConceptSetRequest freeze;
    freeze.set_task(spec->id);
    freeze.set_version(stored.concept_set().version());
    ASSIGN_OR_RETURN(v1::FreezeConceptSetResponse frozen,
                     Call("store.FreezeConceptSet", dl, *stub, &v1::StoreService::StubInterface::FreezeConceptSet, freeze));
    const v1::ConceptSet& set = frozen.concept_set();
    std::printf("task %s: concept set v%d stored and frozen (%d concepts)\n", spec->id.c_str(), set.version(),
                set.concepts_size());
  } else {
    return have_set.status();
  }
  v1::GetSkillLibraryRequest lq;
  lq.set_task(spec->id);
  auto have_lib = Call("store.GetSkillLibrary", dl, *stub, &v1::StoreService::StubInterface::GetSkillLibrary, lq);
  if (have_lib.ok() && have_lib->library().has_training_defaults()) {
    std::printf("task %s: skill library already stored (%d skills)\n", spec->id.c_str(),
                have_lib->library().skills_size());
    return absl::OkStatus();
  }
  if (have_lib.ok()) {
    // A library stored before training defaults existed: add the task's, keep the rest.
    v1::PutSkillLibraryRequest put;
    *put.mutable_library() = have_lib->library();
    *put.mutable_library()->mutable_training_defaults() = sim::SkillLibraryProto(*spec).training_defaults();
    ASSIGN_OR_RETURN(v1::PutSkillLibraryResponse r,
                     Call("store.PutSkillLibrary", dl, *stub, &v1::StoreService::StubInterface::PutSkillLibrary, put));
    const v1::SkillLibrary& stored = r.library();
    std::printf("task %s: skill library already stored (%d skills); training defaults added (lambda %g, depth %d)\n",
                spec->id.c_str(), stored.skills_size(), stored.training_defaults().skill_loss_weight(),
                stored.training_defaults().max_depth());
    return absl::OkStatus();
  }
  if (have_lib.status().code() != absl::StatusCode::kNotFound) return have_lib.status();
  v1::PutSkillLibraryRequest put;
  *put.mutable_library() = sim::SkillLibraryProto(*spec);
  ASSIGN_OR_RETURN(v1::PutSkillLibraryResponse r,
                   Call("store.PutSkillLibrary", dl, *stub, &v1::StoreService::StubInterface::PutSkillLibrary, put));
  const v1::SkillLibrary& stored = r.library();
  std::printf("task %s: skill library stored (%d skills, expert sequence of %d)\n", spec->id.c_str(),
              stored.skills_size(), stored.expert_sequence_size());
  return absl::OkStatus();
}

void ProgressBar(const v1::TrainingJob& j) {
  const double frac = j.total_steps() > 0 ? static_cast<double>(j.step()) / static_cast<double>(j.total_steps()) : 0;
  const int width = 30;
  const int filled = static_cast<int>(frac * width + 0.5);
  std::string bar(filled, '#');
  bar.append(width - filled, '.');
  std::fprintf(stderr, "\r%-13s [%s] %5.1f%%  loss %.4f  eta %4.0fs ", EnumLabel(v1::TrainingStage_Name(j.stage()), "TRAINING_STAGE_").c_str(), bar.c_str(), frac * 100,
               j.loss(), j.eta_s());
  std::fflush(stderr);
}

// Long by design: a flat list of the command's flags, each checked where it is read.
absl::Status Train(Args& a) {
  ASSIGN_OR_RETURN(StackAddresses addr, AddressesFromFlags(a));
  const int dl = ClientDeadline(a);
  v1::StartTrainingRequest req;
  ASSIGN_OR_RETURN(std::string task, a.Required("task"));
  req.set_task(task);
  const std::string lambda = a.Get("lambda", "");
  if (!lambda.empty()) {
    char* end = nullptr;
    const double v = std::strtod(lambda.c_str(), &end);
    if (*end != '\0' || v < 0) return absl::InvalidArgumentError(absl::StrCat("--lambda '", lambda, "' is not a number >= 0"));
    req.set_skill_loss_weight(v);
  }
  if (a.Has("max-depth")) {
    ASSIGN_OR_RETURN(int depth, a.Int("max-depth", 7));
    req.set_max_depth(depth);
  }
  req.set_history(!a.Bool("no-history"));
  if (a.Has("decision-concepts")) {
    const std::string v = a.Get("decision-concepts", "");
    if (v != "choose" && v != "held-out" && v != "in-sample")
      return absl::InvalidArgumentError(
          absl::StrCat("--decision-concepts: '", v, "' is not choose, held-out or in-sample"));
    req.set_decision_concepts(v == "choose"     ? v1::DECISION_CONCEPTS_CHOOSE
                              : v == "held-out" ? v1::DECISION_CONCEPTS_HELD_OUT
                                                : v1::DECISION_CONCEPTS_IN_SAMPLE);
  }
  ASSIGN_OR_RETURN(int seed, a.Int("seed", 0));
  req.set_seed(static_cast<uint32_t>(seed));
  const std::string encoder = a.Get("encoder", "classic");
  if (encoder != "classic" && encoder != "onnx")
    return absl::InvalidArgumentError(absl::StrCat("--encoder: '", encoder, "' is not classic or onnx"));
  req.set_encoder(encoder == "onnx" ? v1::ENCODER_KIND_ONNX : v1::ENCODER_KIND_CLASSIC);
  req.set_onnx_model_path(a.Get("onnx-model", ""));
  req.set_onnx_output_layer(a.Get("onnx-output-layer", ""));
  req.set_onnx_pooling(a.Get("onnx-pooling", ""));
  ASSIGN_OR_RETURN(const int input_size, a.Int("onnx-input-size", 0));
  if (input_size < 0) return absl::InvalidArgumentError(absl::StrCat("--onnx-input-size must be >= 0, got ", input_size));
  req.set_onnx_input_size(input_size);
  for (const absl::string_view side : absl::StrSplit(a.Get("onnx-extra-input-sizes", ""), ',', absl::SkipEmpty())) {
    int v = 0;
    if (!absl::SimpleAtoi(side, &v) || v <= 0)
      return absl::InvalidArgumentError(
          absl::StrCat("--onnx-extra-input-sizes: '", side, "' is not a positive number of pixels"));
    req.add_onnx_extra_input_sizes(v);
  }
  for (const char* name : {"weight-decay", "label-smoothing"}) {
    if (!a.Has(name)) continue;
    ASSIGN_OR_RETURN(double v, a.Double(name, 0.0));
    if (std::string(name) == "weight-decay") req.set_weight_decay(v);
    else req.set_label_smoothing(v);
  }
  ASSIGN_OR_RETURN(int steps, a.Int("steps", 1000));
  req.set_steps(steps);
  req.set_annotator(a.Get("annotator", "sim-vlm"));
  req.set_validation_fraction(0.2);
  for (const auto& e : a.All("episode")) req.add_episode_ids(e);
  req.set_activate(a.Bool("activate"));
  const bool no_wait = a.Bool("no-wait");
  RETURN_IF_ERROR(a.CheckAllUsed());
  auto stub = v1::TrainerService::NewStub(MakeChannel(addr.trainer));
  ASSIGN_OR_RETURN(v1::StartTrainingResponse started,
                   Call("trainer.StartTraining", dl, *stub, &v1::TrainerService::StubInterface::StartTraining, req));
  const v1::TrainingJob& job = started.job();
  std::fprintf(stderr, "job %s started\n", job.job_id().c_str());
  FILE* info = no_wait ? stderr : stdout;  // --no-wait prints only the job id on stdout
  if (req.encoder() == v1::ENCODER_KIND_ONNX) {
    const std::string side = req.onnx_input_size() > 0 ? absl::StrCat(req.onnx_input_size(), "x", req.onnx_input_size())
                                                       : std::string("the encoder's default side");
    std::fprintf(info, "encoder: pretrained ONNX model %s (%s, read at %s)\n", req.onnx_model_path().c_str(),
                req.onnx_output_layer().empty() ? "last 4-D feature map, pyramid-pooled" : req.onnx_output_layer().c_str(),
                side.c_str());
  } else {
    std::fprintf(info, "encoder: the embedded classic encoder (no pretrained weights). For the pretrained path pass\n"
                "  --encoder onnx --onnx-model MODEL.onnx (e.g. a ResNet-18 from scripts/export_resnet18.py)\n");
  }
  std::fflush(info);
  if (no_wait) {
    std::printf("%s\n", job.job_id().c_str());
    return absl::OkStatus();
  }
  grpc::ClientContext ctx;
  services::SetDeadline(&ctx, 3600 * 1000);
  v1::WatchJobRequest wr;
  wr.set_job_id(job.job_id());
  auto reader = stub->WatchJob(&ctx, wr);
  v1::TrainingJob last = job;
  RETURN_IF_ERROR(services::ReadStream<v1::WatchJobResponse>("trainer.WatchJob", &ctx, reader.get(), [&](const v1::WatchJobResponse& item) {
    const v1::TrainingJob& j = item.job();
    last = j;
    ProgressBar(j);
    return true;
  }));
  std::fprintf(stderr, "\n");
  if (last.state() != v1::JOB_STATE_SUCCEEDED)
    return absl::AbortedError(absl::StrCat("job ", last.job_id(), " ", v1::JobState_Name(last.state()),
                                           last.error().empty() ? "" : ": " + last.error()));
  std::printf("model %s registered", last.model_version().c_str());
  for (const auto& [k, v] : last.metrics()) std::printf("  %s=%.4g", k.c_str(), v);
  std::printf("\nfeatures: %lld from cache, %lld encoded\n", static_cast<long long>(last.cached_features()),
              static_cast<long long>(last.encoded_features()));
  return absl::OkStatus();
}

absl::Status ModelsList(Args& a) {
  ASSIGN_OR_RETURN(StackAddresses addr, AddressesFromFlags(a));
  const int dl = ClientDeadline(a);
  v1::ListModelsRequest req;
  req.set_task(a.Get("task", ""));
  RETURN_IF_ERROR(a.CheckAllUsed());
  auto stub = v1::StoreService::NewStub(MakeChannel(addr.store));
  ASSIGN_OR_RETURN(v1::ListModelsResponse r, Call("store.ListModels", dl, *stub, &v1::StoreService::StubInterface::ListModels, req));
  std::printf("%-24s %-14s %-6s %-7s %-6s %s\n", "version", "task", "active", "history", "nodes", "metrics");
  for (const auto& m : r.models()) {
    std::string metrics;
    for (const auto& [k, v] : m.metrics()) absl::StrAppend(&metrics, k, "=", absl::StrFormat("%.3g", v), " ");
    std::printf("%-24s %-14s %-6s %-7s %-6d %s\n", m.model_version().c_str(), m.task().c_str(), m.active() ? "*" : "",
                m.history() ? "yes" : "no", m.num_nodes(), metrics.c_str());
  }
  return absl::OkStatus();
}

absl::Status ModelsActivate(Args& a) {
  ASSIGN_OR_RETURN(StackAddresses addr, AddressesFromFlags(a));
  const int dl = ClientDeadline(a);
  RETURN_IF_ERROR(a.CheckAllUsed());
  if (a.positional().size() != 1) return absl::InvalidArgumentError("give one model version: ctree models activate VERSION");
  v1::DeployModelRequest req;
  req.set_model_version(a.positional()[0]);
  auto stub = v1::TrainerService::NewStub(MakeChannel(addr.trainer));
  ASSIGN_OR_RETURN(v1::DeployModelResponse deployed,
                   Call("trainer.DeployModel", dl, *stub, &v1::TrainerService::StubInterface::DeployModel, req));
  const v1::ModelInfo& m = deployed.model();
  std::printf("activated %s for task %s\n", m.model_version().c_str(), m.task().c_str());
  return absl::OkStatus();
}

absl::Status Predict(Args& a) {
  ASSIGN_OR_RETURN(StackAddresses addr, AddressesFromFlags(a));
  const int dl = ClientDeadline(a);
  ASSIGN_OR_RETURN(std::string task, a.Required("task"));
  ASSIGN_OR_RETURN(std::string image, a.Required("image"));
  v1::PredictRequest req;
  req.set_task(task);
  req.set_episode_id(a.Get("episode", ""));
  req.set_robot_id(a.Get("robot", ""));
  req.set_expected_skill(a.Get("expected", ""));
  ASSIGN_OR_RETURN(int step, a.Int("step", -1));
  req.set_step(step);
  RETURN_IF_ERROR(a.CheckAllUsed());
  ASSIGN_OR_RETURN(std::string bytes, util::ReadFile(image));
  const bool jpeg = bytes.size() > 2 && static_cast<unsigned char>(bytes[0]) == 0xFF && static_cast<unsigned char>(bytes[1]) == 0xD8;
  req.mutable_frame()->set_image(std::move(bytes));
  req.mutable_frame()->set_encoding(jpeg ? v1::IMAGE_ENCODING_JPEG : v1::IMAGE_ENCODING_PNG);
  req.mutable_frame()->set_robot_id(req.robot_id());
  auto stub = v1::PolicyService::NewStub(MakeChannel(addr.policy));
  ASSIGN_OR_RETURN(v1::PredictResponse r, Call("policy.Predict", dl, *stub, &v1::PolicyService::StubInterface::Predict, req));
  const v1::Decision& d = r.decision();
  PrintDecision(d);
  return absl::OkStatus();
}

// One decision's hops (DecisionTimings), for `ctree audit --timings`.
std::string TimingsLine(const v1::DecisionTimings& t) {
  return absl::StrFormat(
      "    ms: ingest %.2f  ready->gateway %.2f  decode %.2f  encoder %.2f  concept layer %.2f  concept call %.2f  "
      "tree %.3f  store %.2f  policy call %.2f  command record %.2f  command %.2f\n",
      t.ingest_ms(), t.frame_wait_ms(), t.decode_ms(), t.encode_ms(), t.concept_layer_ms(), t.concept_ms(), t.tree_ms(),
      t.store_ms(), t.predict_ms(), t.command_record_ms(), t.command_ms());
}

// decision id -> the hops its step recorded, from the episode's stored report.
absl::StatusOr<std::map<std::string, v1::DecisionTimings>> StepTimings(const StackAddresses& addr,
                                                                        const std::string& episode, int dl) {
  if (episode.empty()) return absl::InvalidArgumentError("--timings needs --episode E (they are in its run report)");
  auto store = v1::StoreService::NewStub(MakeChannel(addr.store));
  v1::GetEpisodeReportRequest req;
  req.set_episode_id(episode);
  ASSIGN_OR_RETURN(auto r, Call("store.GetEpisodeReport", dl, *store, &v1::StoreService::StubInterface::GetEpisodeReport, req));
  std::map<std::string, v1::DecisionTimings> out;
  for (const auto& s : r.report().steps())
    if (!s.decision_id().empty()) out[s.decision_id()] = s.timings();
  return out;
}

absl::Status Audit(Args& a) {
  ASSIGN_OR_RETURN(StackAddresses addr, AddressesFromFlags(a));
  v1::AuditRequest req;
  req.set_episode_id(a.Get("episode", ""));
  req.set_robot_id(a.Get("robot", ""));
  req.set_model_version(a.Get("model", ""));
  req.set_predicted_skill(a.Get("skill", ""));
  req.set_expected_skill(a.Get("expected", ""));
  req.set_mismatch_only(a.Bool("mismatch"));
  req.set_concept_on_path(a.Get("concept", ""));
  const std::string iv = a.Get("intervened", "");
  if (iv == "yes") req.set_intervened(v1::INTERVENTION_FILTER_INTERVENED);
  else if (iv == "no") req.set_intervened(v1::INTERVENTION_FILTER_NOT_INTERVENED);
  else if (!iv.empty()) return absl::InvalidArgumentError("--intervened takes yes or no");
  ASSIGN_OR_RETURN(int since, a.Int("since", 0));
  ASSIGN_OR_RETURN(int until, a.Int("until", 0));
  if (since > 0) req.mutable_since()->set_seconds(since);
  if (until > 0) req.mutable_until()->set_seconds(until);
  ASSIGN_OR_RETURN(int limit, a.Int("limit", 100));
  req.set_limit(limit);
  const bool paths = a.Bool("paths");
  const bool with_timings = a.Bool("timings");
  const int dl = ClientDeadline(a);
  RETURN_IF_ERROR(a.CheckAllUsed());
  std::map<std::string, v1::DecisionTimings> timings;
  if (with_timings) {
    ASSIGN_OR_RETURN(timings, StepTimings(addr, req.episode_id(), dl));
  }
  auto stub = v1::StoreService::NewStub(MakeChannel(addr.store));
  grpc::ClientContext ctx;
  services::SetDeadline(&ctx, dl);
  auto reader = stub->Audit(&ctx, req);
  std::printf("%-36s %-22s %-4s %-28s %-28s %-6s %s\n", "decision", "episode", "step", "skill", "expected", "margin",
              "path");
  int n = 0;
  RETURN_IF_ERROR(services::ReadStream<v1::AuditResponse>("store.Audit", &ctx, reader.get(), [&](const v1::AuditResponse& p) {
    for (const auto& d : p.decisions()) {
      std::string path;
      for (const auto& st : d.path().steps())
        absl::StrAppend(&path, path.empty() ? "" : " ", st.copy() == v1::CONCEPT_COPY_HISTORY ? "prev_" : "",
                        st.concept_name(), st.branch() == v1::BRANCH_LEFT ? "=F" : "=T");
      std::printf("%-36s %-22s %-4d %-28s %-28s %-6.3f %s%s\n", d.decision_id().c_str(), d.episode_id().c_str(), d.step(),
                  d.skill().c_str(), d.expected_skill().c_str(), d.min_margin(), path.c_str(),
                  d.intervened() ? "  [intervened]" : "");
      if (paths) std::fputs(Path(d.path()).c_str(), stdout);
      if (auto t = timings.find(d.decision_id()); t != timings.end()) std::fputs(TimingsLine(t->second).c_str(), stdout);
      ++n;
    }
    return true;
  }));
  std::printf("%d decisions\n", n);
  return absl::OkStatus();
}

absl::Status Explain(Args& a) {
  ASSIGN_OR_RETURN(StackAddresses addr, AddressesFromFlags(a));
  const int dl = ClientDeadline(a);
  RETURN_IF_ERROR(a.CheckAllUsed());
  ASSIGN_OR_RETURN(std::string id, OneId(a, "explain"));
  v1::ExplainRequest req;
  req.set_decision_id(id);
  auto stub = v1::PolicyService::NewStub(MakeChannel(addr.policy));
  ASSIGN_OR_RETURN(v1::ExplainResponse r, Call("policy.Explain", dl, *stub, &v1::PolicyService::StubInterface::Explain, req));
  const v1::Decision& d = r.decision();
  PrintDecision(d);
  return absl::OkStatus();
}

absl::Status Intervene(Args& a) {
  ASSIGN_OR_RETURN(StackAddresses addr, AddressesFromFlags(a));
  const int dl = ClientDeadline(a);
  const auto sets = a.All("set");
  v1::InterveneRequest req;
  req.set_operator_id(a.Get("operator", ""));
  RETURN_IF_ERROR(a.CheckAllUsed());
  ASSIGN_OR_RETURN(std::string id, OneId(a, "intervene"));
  req.set_decision_id(id);
  if (sets.empty()) return absl::InvalidArgumentError("give at least one --set concept=value (prev_<concept> for the history copy)");
  for (const auto& s : sets) {
    const size_t eq = s.rfind('=');
    if (eq == std::string::npos || eq == 0) return absl::InvalidArgumentError(absl::StrCat("--set '", s, "' is not concept=value"));
    std::string name = s.substr(0, eq);
    char* end = nullptr;
    const double v = std::strtod(s.c_str() + eq + 1, &end);
    if (*end != '\0' || eq + 1 == s.size()) return absl::InvalidArgumentError(absl::StrCat("--set '", s, "': value is not a number"));
    auto* e = req.add_edits();
    if (name.rfind("prev_", 0) == 0) {
      e->set_copy(v1::CONCEPT_COPY_HISTORY);
      name = name.substr(5);
    } else {
      e->set_copy(v1::CONCEPT_COPY_CURRENT);
    }
    e->set_concept_name(name);
    e->set_value(v);
  }
  auto stub = v1::PolicyService::NewStub(MakeChannel(addr.policy));
  ASSIGN_OR_RETURN(v1::InterveneResponse r, Call("policy.Intervene", dl, *stub, &v1::PolicyService::StubInterface::Intervene, req));
  const v1::Intervention& iv = r.intervention();
  std::printf("intervention %s on decision %s\n  new skill %s\n%s", iv.intervention_id().c_str(), iv.decision_id().c_str(),
              iv.new_skill().c_str(), Path(iv.new_path()).c_str());
  return absl::OkStatus();
}

absl::Status Diagnose(Args& a) {
  ASSIGN_OR_RETURN(StackAddresses addr, AddressesFromFlags(a));
  const int dl = ClientDeadline(a);
  v1::DiagnoseRequest req;
  req.set_expected_skill(a.Get("expected", ""));
  RETURN_IF_ERROR(a.CheckAllUsed());
  ASSIGN_OR_RETURN(std::string id, OneId(a, "diagnose"));
  req.set_decision_id(id);
  auto stub = v1::PolicyService::NewStub(MakeChannel(addr.policy));
  ASSIGN_OR_RETURN(v1::DiagnoseResponse d, Call("policy.Diagnose", dl, *stub, &v1::PolicyService::StubInterface::Diagnose, req));
  std::string sets;
  for (const v1::ConceptEdit& e : d.edits())
    absl::StrAppend(&sets, " --set ", e.copy() == v1::CONCEPT_COPY_HISTORY ? "prev_" : "", e.concept_name(), "=",
                    absl::StrFormat("%.9g", e.value()));
  const std::string lower = d.has_lower_bound() ? absl::StrFormat("%.4f", d.lower_bound()) : "-inf";
  const std::string upper = d.has_upper_bound() ? absl::StrFormat("%.4f", d.upper_bound()) : "+inf";
  std::printf("predicted %s, expected %s\n  divergent node %d (shared prefix %d, nearest correct leaf %d)\n"
              "  concept %s (%s) = %.4f, threshold %.4f: went %s, needs %s; the correct path allows (%s, %s]\n"
              "%s  suggested: ctree intervene %s%s\n  skill after that edit: %s\n",
              d.predicted_skill().c_str(), d.expected_skill().c_str(), d.divergent_node(), d.shared_prefix(),
              d.target_leaf(), d.concept_name().c_str(), d.copy() == v1::CONCEPT_COPY_HISTORY ? "history c_{t-1}" : "current c_t",
              d.value(), d.threshold(), d.taken() == v1::BRANCH_LEFT ? "false" : "true",
              d.required() == v1::BRANCH_LEFT ? "false" : "true", lower.c_str(), upper.c_str(),
              d.single_edit() ? "" : "  no single-concept edit reaches that path: the other concepts it needs are edited too\n",
              d.decision_id().c_str(), sets.c_str(), d.skill_after_edit().c_str());
  return absl::OkStatus();
}

absl::Status ExportModel(Args& a) {
  ASSIGN_OR_RETURN(StackAddresses addr, AddressesFromFlags(a));
  v1::ExportRequest req;
  req.set_task(a.Get("task", ""));
  req.set_model_version(a.Get("model", ""));
  const std::string format = a.Get("format", "text");
  const std::string out = a.Get("out", "");
  const int dl = ClientDeadline(a);
  RETURN_IF_ERROR(a.CheckAllUsed());
  if (req.task().empty() && req.model_version().empty()) return absl::InvalidArgumentError("give --task T or --model VERSION");
  if (format == "text") req.set_format(v1::EXPORT_FORMAT_TEXT);
  else if (format == "dot") req.set_format(v1::EXPORT_FORMAT_DOT);
  else if (format == "json") req.set_format(v1::EXPORT_FORMAT_JSON);
  else return absl::InvalidArgumentError(absl::StrCat("unknown --format '", format, "' (text, dot or json)"));
  auto stub = v1::PolicyService::NewStub(MakeChannel(addr.policy));
  ASSIGN_OR_RETURN(v1::ExportResponse r, Call("policy.Export", dl, *stub, &v1::PolicyService::StubInterface::Export, req));
  if (out.empty()) {
    std::fputs(r.text().c_str(), stdout);
    return absl::OkStatus();
  }
  if (format == "dot" && !out.ends_with(".dot")) return tree::RenderDot(r.text(), out);
  return util::WriteFile(out, r.text());
}

const char kAddr[] =
    "  Addresses: --data DIR (read DIR/stack.json written by `ctree stack up`), or --store/--policy/--trainer ADDR;\n"
    "  default var/ctree/stack.json, else 127.0.0.1:50051-50056. --deadline-ms N (default 30000).\n";

std::vector<Command> ClientCommands() {
  return {
      {"store", "init-task", "register a simulated task's concept set and skill library (idempotent)",
       std::string("usage: ctree store init-task --task heat-bread\n") + kAddr, {}, StoreInitTask},
      {"store", "backup", "a consistent copy of the store's database (SQLite online backup) to a local file",
       std::string("usage: ctree store backup --out FILE\n") + kAddr, {}, StoreBackup},
      {"store", "import", "import episode directories (simulator format) into the store, atomically",
       std::string("usage: ctree store import DIR [DIR ...] [--episode-id ID] [--robot R]\n") + kAddr, {}, StoreImport},
      {"train", "", "train a model over RPC, with a progress bar",
       std::string("usage: ctree train --task T [--lambda L] [--max-depth D] [--no-history] [--seed 0] [--steps 1000]\n"
                   "                   [--encoder classic|onnx --onnx-model PATH [--onnx-pooling pyramid|global|flatten]\n"
                   "                    [--onnx-input-size N] [--onnx-extra-input-sizes N,...]]\n"
                   "                   [--decision-concepts choose|held-out|in-sample]\n"
                   "                   [--weight-decay 0] [--label-smoothing 0] [--episode ID ...] [--annotator sim-vlm]\n"
                   "                   [--activate] [--no-wait]\n"
                   "  Unset --lambda / --max-depth: the task's training defaults (its skill library; else 0.1 / 7).\n") +
           kAddr,
       {"no-history", "activate", "no-wait"}, Train},
      {"models", "list", "registered models", std::string("usage: ctree models list [--task T]\n") + kAddr, {}, ModelsList},
      {"models", "activate", "make a model active (concept and policy services switch)",
       std::string("usage: ctree models activate VERSION\n") + kAddr, {}, ModelsActivate},
      {"predict", "", "predict the next skill for an image",
       std::string("usage: ctree predict --task T --image FILE [--episode E] [--robot R] [--step N] [--expected SKILL]\n"
                   "  With --episode, the policy keeps c_{t-1} for the episode (history models).\n") + kAddr,
       {}, Predict},
      {"audit", "", "stored decisions, filtered, as a table",
       std::string("usage: ctree audit [--episode E] [--robot R] [--model V] [--skill S] [--expected S] [--mismatch]\n"
                   "                   [--concept C] [--intervened yes|no] [--since UNIX_S] [--until UNIX_S] [--limit 100]\n"
                   "                   [--paths] [--timings]\n"
                   "  --timings (with --episode): each decision's hops in ms, from the episode's run report.\n") + kAddr,
       {"mismatch", "paths", "timings"}, Audit},
      {"explain", "", "a stored decision and its path", std::string("usage: ctree explain DECISION\n") + kAddr, {}, Explain},
      {"intervene", "", "edit concepts of a stored decision and see the new path (stored)",
       std::string("usage: ctree intervene DECISION --set concept=value [--set prev_concept=value] [--operator NAME]\n") + kAddr,
       {}, Intervene},
      {"export", "", "the active (or a given) model's tree from the policy service",
       std::string("usage: ctree export --task T | --model VERSION [--format text|dot|json] [--out FILE(.svg/.png renders DOT)]\n") + kAddr,
       {}, ExportModel},
      {"diagnose", "", "the divergent node and concept of a wrong decision",
       std::string("usage: ctree diagnose DECISION [--expected SKILL]\n") + kAddr, {}, Diagnose},
  };
}

}  // namespace

CT_REGISTER_COMMANDS(ClientCommands);

}  // namespace concepttree::cli
