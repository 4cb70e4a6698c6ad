#include "services/store/store_service.h"

#include <stdlib.h>

#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "absl/strings/str_cat.h"
#include "services/common/request_limits.h"
#include "services/common/server.h"
#include "services/common/timestamp.h"

namespace concepttree::services {
namespace {

// A call whose deadline has passed or whose client has gone is not worth starting.
bool Gone(grpc::ServerContext* ctx, grpc::Status* why) {
  if (!ctx->IsCancelled()) return false;
  *why = grpc::Status(grpc::StatusCode::CANCELLED, "the call was cancelled or its deadline passed before it ran");
  return true;
}

template <typename T, typename Out>
grpc::Status Reply(absl::StatusOr<T> r, Out* out) {
  if (!r.ok()) return ToGrpcStatus(r.status());
  *out = *std::move(r);
  return grpc::Status::OK;
}

template <typename T, typename Field>
grpc::Status ReplyList(absl::StatusOr<std::vector<T>> r, Field* field) {
  if (!r.ok()) return ToGrpcStatus(r.status());
  for (T& item : *r) *field->Add() = std::move(item);
  return grpc::Status::OK;
}

// Streams stop when the client goes away; the Store then sees a non-OK callback status.
absl::Status ClientGone() { return absl::CancelledError("the client cancelled the stream or went away"); }

// The RPC envelopes ↔ the Store's library types (common/store/store_types.h).
store::FrameQuery ToFrameQuery(const v1::ListFramesRequest& req) {
  return store::FrameQuery{.episode_id = req.episode_id(),
                           .with_images = req.with_images(),
                           .decision_frames_only = req.decision_frames_only()};
}

store::FeatureKey ToFeatureKey(const std::string& encoder_id, const std::string& encoder_version) {
  return store::FeatureKey{.encoder_id = encoder_id, .encoder_version = encoder_version};
}

std::vector<store::FrameFeatureVector> ToFeatureVectors(
    const google::protobuf::RepeatedPtrField<v1::FrameFeatures>& features) {
  std::vector<store::FrameFeatureVector> out;
  out.reserve(features.size());
  for (const v1::FrameFeatures& f : features)
    out.push_back({.frame_id = f.frame_id(), .values = std::vector<float>(f.values().begin(), f.values().end())});
  return out;
}

void ToResponse(const store::FeatureLookup& lookup, v1::GetFeaturesResponse* out) {
  for (const store::FrameFeatureVector& f : lookup.found) {
    v1::FrameFeatures* ff = out->add_features();
    ff->set_frame_id(f.frame_id);
    ff->mutable_values()->Add(f.values.begin(), f.values.end());
  }
  out->mutable_missing_frame_ids()->Add(lookup.missing_frame_ids.begin(), lookup.missing_frame_ids.end());
}

absl::StatusOr<store::AuditQuery> ToAuditQuery(const v1::AuditRequest& req) {
  using Intervened = store::AuditQuery::Intervened;
  Intervened intervened = Intervened::kEither;
  switch (req.intervened()) {
    case v1::INTERVENTION_FILTER_ANY: break;
    case v1::INTERVENTION_FILTER_INTERVENED: intervened = Intervened::kYes; break;
    case v1::INTERVENTION_FILTER_NOT_INTERVENED: intervened = Intervened::kNo; break;
    default:
      return absl::InvalidArgumentError(absl::StrCat(
          "audit.intervened must be INTERVENTION_FILTER_ANY (0), _INTERVENED (1) or _NOT_INTERVENED (2), got ",
          req.intervened()));
  }
  store::AuditQuery q{.episode_id = req.episode_id(),
                      .robot_id = req.robot_id(),
                      .model_version = req.model_version(),
                      .predicted_skill = req.predicted_skill(),
                      .expected_skill = req.expected_skill(),
                      .mismatch_only = req.mismatch_only(),
                      .concept_on_path = req.concept_on_path(),
                      .intervened = intervened,
                      .page_size = req.page_size(),
                      .limit = req.limit()};
  if (req.has_since()) q.since_ns = TimestampToNs(req.since());
  if (req.has_until()) q.until_ns = TimestampToNs(req.until());
  return q;
}

v1::AuditResponse ToResponse(const store::AuditPage& page) {
  v1::AuditResponse out;
  out.mutable_decisions()->Add(page.decisions.begin(), page.decisions.end());
  out.set_page(page.page);
  out.set_last(page.last);
  return out;
}

}  // namespace

#define CT_STORE_CHECK_CALL(ctx)            \
  do {                                      \
    grpc::Status gone_;                     \
    if (Gone(ctx, &gone_)) return gone_;    \
  } while (0)

grpc::Status StoreServiceImpl::PutConceptSet(grpc::ServerContext* ctx, const v1::PutConceptSetRequest* req,
                                             v1::PutConceptSetResponse* out) {
  if (grpc::Status size = CheckRequestSize(*req); !size.ok()) return size;
  CT_STORE_CHECK_CALL(ctx);
  return Reply(store_->PutConceptSet(req->concept_set()), out->mutable_concept_set());
}

grpc::Status StoreServiceImpl::FreezeConceptSet(grpc::ServerContext* ctx, const v1::FreezeConceptSetRequest* req,
                                                v1::FreezeConceptSetResponse* out) {
  if (grpc::Status size = CheckRequestSize(*req); !size.ok()) return size;
  CT_STORE_CHECK_CALL(ctx);
  return Reply(store_->FreezeConceptSet(req->task(), req->version()), out->mutable_concept_set());
}

grpc::Status StoreServiceImpl::GetConceptSet(grpc::ServerContext* ctx, const v1::GetConceptSetRequest* req,
                                             v1::GetConceptSetResponse* out) {
  if (grpc::Status size = CheckRequestSize(*req); !size.ok()) return size;
  CT_STORE_CHECK_CALL(ctx);
  return Reply(store_->GetConceptSet(req->task(), req->version()), out->mutable_concept_set());
}

grpc::Status StoreServiceImpl::ListConceptSets(grpc::ServerContext* ctx, const v1::ListConceptSetsRequest* req,
                                               v1::ListConceptSetsResponse* out) {
  if (grpc::Status size = CheckRequestSize(*req); !size.ok()) return size;
  CT_STORE_CHECK_CALL(ctx);
  return ReplyList(store_->ListConceptSets(req->task()), out->mutable_concept_sets());
}

grpc::Status StoreServiceImpl::PutSkillLibrary(grpc::ServerContext* ctx, const v1::PutSkillLibraryRequest* req,
                                               v1::PutSkillLibraryResponse* out) {
  if (grpc::Status size = CheckRequestSize(*req); !size.ok()) return size;
  CT_STORE_CHECK_CALL(ctx);
  return Reply(store_->PutSkillLibrary(req->library()), out->mutable_library());
}

grpc::Status StoreServiceImpl::GetSkillLibrary(grpc::ServerContext* ctx, const v1::GetSkillLibraryRequest* req,
                                               v1::GetSkillLibraryResponse* out) {
  if (grpc::Status size = CheckRequestSize(*req); !size.ok()) return size;
  CT_STORE_CHECK_CALL(ctx);
  return Reply(store_->GetSkillLibrary(req->task()), out->mutable_library());
}

grpc::Status StoreServiceImpl::ListTasks(grpc::ServerContext* ctx, const v1::ListTasksRequest*req,
                                         v1::ListTasksResponse* out) {
  if (grpc::Status size = CheckRequestSize(*req); !size.ok()) return size;
  CT_STORE_CHECK_CALL(ctx);
  return ReplyList(store_->ListTasks(), out->mutable_tasks());
}

namespace {

// A path the store may import from: inside `root` once every link is resolved, and no
// symbolic link inside the episode directory (a frame file must not lead out of it). Every
// refusal has the same message, whether the path exists or not. A directory inside the
// root that does not exist is left to the import (NOT_FOUND), which may say so.
absl::Status CheckImportPath(const std::string& root_dir, const std::string& requested) {
  const absl::Status refused = absl::PermissionDeniedError(absl::StrCat(
      "import_episode.path '", requested, "' is not an episode directory the store may import (inside its import root '",
      root_dir, "', with no symbolic links)"));
  namespace fs = std::filesystem;
  std::error_code ec;
  const fs::path root = fs::weakly_canonical(root_dir, ec);
  if (ec) return refused;
  const fs::path path = fs::weakly_canonical(requested, ec);
  if (ec) return refused;
  const fs::path rel = path.lexically_relative(root);
  if (rel.empty() || *rel.begin() == "..") return refused;
  if (!fs::exists(path, ec)) return absl::OkStatus();
  for (fs::recursive_directory_iterator it(path, fs::directory_options::none, ec), end; !ec && it != end;
       it.increment(ec)) {
    if (it->is_symlink(ec)) return refused;
    if (it.depth() > 3) it.disable_recursion_pending();  // an episode is episode.json + frames/
  }
  return ec ? refused : absl::OkStatus();
}

}  // namespace

grpc::Status StoreServiceImpl::ImportEpisode(grpc::ServerContext* ctx, const v1::ImportEpisodeRequest* req,
                                             v1::ImportEpisodeResponse* out) {
  if (grpc::Status size = CheckRequestSize(*req); !size.ok()) return size;
  CT_STORE_CHECK_CALL(ctx);
  if (req->path().empty()) return ToGrpcStatus(absl::InvalidArgumentError("import_episode.path is empty"));
  if (!options_.import_root.empty())
    if (absl::Status s = CheckImportPath(options_.import_root, req->path()); !s.ok()) return ToGrpcStatus(s);
  return Reply(store_->ImportEpisodeDir(req->path(), req->episode_id(), req->robot_id()), out->mutable_episode());
}

grpc::Status StoreServiceImpl::CreateEpisode(grpc::ServerContext* ctx, const v1::CreateEpisodeRequest* req, v1::CreateEpisodeResponse* out) {
  if (grpc::Status size = CheckRequestSize(*req); !size.ok()) return size;
  CT_STORE_CHECK_CALL(ctx);
  return Reply(store_->CreateEpisode(req->episode()), out->mutable_episode());
}

grpc::Status StoreServiceImpl::GetEpisode(grpc::ServerContext* ctx, const v1::GetEpisodeRequest* req,
                                          v1::GetEpisodeResponse* out) {
  if (grpc::Status size = CheckRequestSize(*req); !size.ok()) return size;
  CT_STORE_CHECK_CALL(ctx);
  return Reply(store_->GetEpisode(req->episode_id()), out->mutable_episode());
}

grpc::Status StoreServiceImpl::ListEpisodes(grpc::ServerContext* ctx, const v1::ListEpisodesRequest* req,
                                            v1::ListEpisodesResponse* out) {
  if (grpc::Status size = CheckRequestSize(*req); !size.ok()) return size;
  CT_STORE_CHECK_CALL(ctx);
  return ReplyList(store_->ListEpisodes(req->task(), req->split()), out->mutable_episodes());
}

grpc::Status StoreServiceImpl::PutFrame(grpc::ServerContext* ctx, const v1::PutFrameRequest* req, v1::PutFrameResponse* out) {
  if (grpc::Status size = CheckRequestSize(*req); !size.ok()) return size;
  CT_STORE_CHECK_CALL(ctx);
  return Reply(store_->PutFrame(req->frame()), out->mutable_frame());
}

grpc::Status StoreServiceImpl::GetFrame(grpc::ServerContext* ctx, const v1::GetFrameRequest* req, v1::GetFrameResponse* out) {
  if (grpc::Status size = CheckRequestSize(*req); !size.ok()) return size;
  CT_STORE_CHECK_CALL(ctx);
  return Reply(store_->GetFrame(req->frame_id()), out->mutable_frame());
}

grpc::Status StoreServiceImpl::ListFrames(grpc::ServerContext* ctx, const v1::ListFramesRequest* req,
                                          grpc::ServerWriter<v1::ListFramesResponse>* writer) {
  if (grpc::Status size = CheckRequestSize(*req); !size.ok()) return size;
  CT_STORE_CHECK_CALL(ctx);
  v1::ListFramesResponse item;
  absl::Status s = store_->ListFrames(ToFrameQuery(*req), [&](const v1::Frame& f) -> absl::Status {
    *item.mutable_frame() = f;
    if (ctx->IsCancelled() || !writer->Write(item)) return ClientGone();
    return absl::OkStatus();
  });
  return ToGrpcStatus(s);
}

grpc::Status StoreServiceImpl::PutLabels(grpc::ServerContext* ctx, const v1::PutLabelsRequest* req,
                                         v1::PutLabelsResponse* out) {
  if (grpc::Status size = CheckRequestSize(*req); !size.ok()) return size;
  CT_STORE_CHECK_CALL(ctx);
  absl::StatusOr<int> n = store_->PutLabels(std::vector<v1::Label>(req->labels().begin(), req->labels().end()));
  if (!n.ok()) return ToGrpcStatus(n.status());
  out->set_stored(*n);
  return grpc::Status::OK;
}

grpc::Status StoreServiceImpl::ListLabels(grpc::ServerContext* ctx, const v1::ListLabelsRequest* req,
                                          v1::ListLabelsResponse* out) {
  if (grpc::Status size = CheckRequestSize(*req); !size.ok()) return size;
  CT_STORE_CHECK_CALL(ctx);
  return ReplyList(store_->ListLabels(req->episode_id(), req->annotator()), out->mutable_labels());
}

grpc::Status StoreServiceImpl::PutFeatures(grpc::ServerContext* ctx, const v1::PutFeaturesRequest* req,
                                           v1::PutFeaturesResponse* out) {
  if (grpc::Status size = CheckRequestSize(*req); !size.ok()) return size;
  CT_STORE_CHECK_CALL(ctx);
  absl::StatusOr<int> n =
      store_->PutFeatures(ToFeatureKey(req->encoder_id(), req->encoder_version()), ToFeatureVectors(req->features()));
  if (!n.ok()) return ToGrpcStatus(n.status());
  out->set_stored(*n);
  return grpc::Status::OK;
}

grpc::Status StoreServiceImpl::GetFeatures(grpc::ServerContext* ctx, const v1::GetFeaturesRequest* req,
                                           v1::GetFeaturesResponse* out) {
  if (grpc::Status size = CheckRequestSize(*req); !size.ok()) return size;
  CT_STORE_CHECK_CALL(ctx);
  absl::StatusOr<store::FeatureLookup> got =
      store_->GetFeatures(ToFeatureKey(req->encoder_id(), req->encoder_version()),
                          std::vector<int64_t>(req->frame_ids().begin(), req->frame_ids().end()));
  if (!got.ok()) return ToGrpcStatus(got.status());
  ToResponse(*got, out);
  return grpc::Status::OK;
}

grpc::Status StoreServiceImpl::PutModel(grpc::ServerContext* ctx, const v1::PutModelRequest* req,
                                        v1::PutModelResponse* out) {
  if (grpc::Status size = CheckRequestSize(*req); !size.ok()) return size;
  CT_STORE_CHECK_CALL(ctx);
  if (!req->has_model()) return ToGrpcStatus(absl::InvalidArgumentError("put_model.model is missing"));
  return Reply(store_->PutModel(req->info(), req->model(), req->activate()), out->mutable_model());
}

grpc::Status StoreServiceImpl::GetModel(grpc::ServerContext* ctx, const v1::GetModelRequest* req,
                                        v1::GetModelResponse* out) {
  if (grpc::Status size = CheckRequestSize(*req); !size.ok()) return size;
  CT_STORE_CHECK_CALL(ctx);
  if (!req->model_version().empty()) {
    absl::StatusOr<v1::GetModelResponse> r = store_->GetModel(req->model_version());
    if (r.ok() && !req->task().empty() && r->info().task() != req->task())
      return ToGrpcStatus(absl::InvalidArgumentError(absl::StrCat("model '", req->model_version(), "' belongs to task '",
                                                                  r->info().task(), "', not '", req->task(), "'")));
    return Reply(std::move(r), out);
  }
  if (req->task().empty())
    return ToGrpcStatus(absl::InvalidArgumentError(
        "get_model needs model_version, or task for the task's active model"));
  return Reply(store_->GetActiveModel(req->task()), out);
}

grpc::Status StoreServiceImpl::ListModels(grpc::ServerContext* ctx, const v1::ListModelsRequest* req,
                                          v1::ListModelsResponse* out) {
  if (grpc::Status size = CheckRequestSize(*req); !size.ok()) return size;
  CT_STORE_CHECK_CALL(ctx);
  return ReplyList(store_->ListModels(req->task()), out->mutable_models());
}

grpc::Status StoreServiceImpl::ActivateModel(grpc::ServerContext* ctx, const v1::ActivateModelRequest* req,
                                             v1::ActivateModelResponse* out) {
  if (grpc::Status size = CheckRequestSize(*req); !size.ok()) return size;
  CT_STORE_CHECK_CALL(ctx);
  return Reply(store_->ActivateModel(req->model_version()), out->mutable_model());
}

grpc::Status StoreServiceImpl::PutDecision(grpc::ServerContext* ctx, const v1::PutDecisionRequest* req, v1::PutDecisionResponse* out) {
  if (grpc::Status size = CheckRequestSize(*req); !size.ok()) return size;
  CT_STORE_CHECK_CALL(ctx);
  return Reply(store_->PutDecision(req->decision()), out->mutable_decision());
}

grpc::Status StoreServiceImpl::GetDecision(grpc::ServerContext* ctx, const v1::GetDecisionRequest* req,
                                           v1::GetDecisionResponse* out) {
  if (grpc::Status size = CheckRequestSize(*req); !size.ok()) return size;
  CT_STORE_CHECK_CALL(ctx);
  return Reply(store_->GetDecision(req->decision_id()), out->mutable_decision());
}

grpc::Status StoreServiceImpl::Audit(grpc::ServerContext* ctx, const v1::AuditRequest* req,
                                     grpc::ServerWriter<v1::AuditResponse>* writer) {
  if (grpc::Status size = CheckRequestSize(*req); !size.ok()) return size;
  CT_STORE_CHECK_CALL(ctx);
  absl::StatusOr<store::AuditQuery> query = ToAuditQuery(*req);
  if (!query.ok()) return ToGrpcStatus(query.status());
  absl::Status s = store_->Audit(*query, [&](const store::AuditPage& page) -> absl::Status {
    if (ctx->IsCancelled() || !writer->Write(ToResponse(page))) return ClientGone();
    return absl::OkStatus();
  });
  return ToGrpcStatus(s);
}

grpc::Status StoreServiceImpl::Backup(grpc::ServerContext* ctx, const v1::BackupRequest*req,
                                      grpc::ServerWriter<v1::BackupResponse>* writer) {
  if (grpc::Status size = CheckRequestSize(*req); !size.ok()) return size;
  CT_STORE_CHECK_CALL(ctx);
  char tmpl[] = "/tmp/ct_store_backup_XXXXXX";
  if (mkdtemp(tmpl) == nullptr) return ToGrpcStatus(absl::UnavailableError("cannot create a directory for the backup"));
  const std::string path = std::string(tmpl) + "/store.db";
  absl::Status s = store_->Backup(path);
  if (s.ok()) {
    std::ifstream in(path, std::ios::binary);
    in.seekg(0, std::ios::end);
    const int64_t total = static_cast<int64_t>(in.tellg());
    in.seekg(0);
    std::string buffer(1 << 20, '\0');
    while (s.ok() && in) {
      in.read(buffer.data(), static_cast<std::streamsize>(buffer.size()));
      const std::streamsize n = in.gcount();
      if (n <= 0) break;
      v1::BackupResponse chunk;
      chunk.set_data(buffer.data(), static_cast<size_t>(n));
      chunk.set_total_bytes(total);
      if (ctx->IsCancelled() || !writer->Write(chunk)) s = ClientGone();
    }
  }
  std::error_code ec;
  std::filesystem::remove_all(tmpl, ec);
  return ToGrpcStatus(s);
}

grpc::Status StoreServiceImpl::PutIntervention(grpc::ServerContext* ctx, const v1::PutInterventionRequest* req,
                                               v1::PutInterventionResponse* out) {
  if (grpc::Status size = CheckRequestSize(*req); !size.ok()) return size;
  CT_STORE_CHECK_CALL(ctx);
  return Reply(store_->PutIntervention(req->intervention()), out->mutable_intervention());
}

grpc::Status StoreServiceImpl::PutLabelAnswer(grpc::ServerContext* ctx, const v1::PutLabelAnswerRequest* req,
                                              v1::PutLabelAnswerResponse* out) {
  if (grpc::Status size = CheckRequestSize(*req); !size.ok()) return size;
  CT_STORE_CHECK_CALL(ctx);
  return Reply(store_->PutLabelAnswer(req->answer()), out->mutable_answer());
}

grpc::Status StoreServiceImpl::FindLabelAnswer(grpc::ServerContext* ctx, const v1::FindLabelAnswerRequest* req,
                                               v1::FindLabelAnswerResponse* out) {
  if (grpc::Status size = CheckRequestSize(*req); !size.ok()) return size;
  CT_STORE_CHECK_CALL(ctx);
  auto found = store_->FindLabelAnswer({.task = req->task(),
                                        .image_sha256 = req->image_sha256(),
                                        .concept_set_version = req->concept_set_version(),
                                        .model = req->model(),
                                        .prompt_version = req->prompt_version()});
  if (!found.ok()) return ToGrpcStatus(found.status());
  if (found->has_value()) *out->mutable_answer() = **found;
  return grpc::Status::OK;
}

grpc::Status StoreServiceImpl::ListLabelAnswers(grpc::ServerContext* ctx, const v1::ListLabelAnswersRequest* req,
                                                v1::ListLabelAnswersResponse* out) {
  if (grpc::Status size = CheckRequestSize(*req); !size.ok()) return size;
  CT_STORE_CHECK_CALL(ctx);
  return ReplyList(store_->ListLabelAnswers(req->episode_id(), req->annotator()), out->mutable_answers());
}

grpc::Status StoreServiceImpl::ListInterventions(grpc::ServerContext* ctx, const v1::ListInterventionsRequest* req,
                                                 v1::ListInterventionsResponse* out) {
  if (grpc::Status size = CheckRequestSize(*req); !size.ok()) return size;
  CT_STORE_CHECK_CALL(ctx);
  return ReplyList(store_->ListInterventions(req->decision_id()), out->mutable_interventions());
}

grpc::Status StoreServiceImpl::PutCounterfactual(grpc::ServerContext* ctx, const v1::PutCounterfactualRequest* req,
                                                 v1::PutCounterfactualResponse* out) {
  if (grpc::Status size = CheckRequestSize(*req); !size.ok()) return size;
  CT_STORE_CHECK_CALL(ctx);
  return Reply(store_->PutCounterfactual(req->counterfactual()), out->mutable_counterfactual());
}

grpc::Status StoreServiceImpl::ListCounterfactuals(grpc::ServerContext* ctx, const v1::ListCounterfactualsRequest* req,
                                                   v1::ListCounterfactualsResponse* out) {
  if (grpc::Status size = CheckRequestSize(*req); !size.ok()) return size;
  CT_STORE_CHECK_CALL(ctx);
  return ReplyList(store_->ListCounterfactuals(req->decision_id()), out->mutable_counterfactuals());
}

grpc::Status StoreServiceImpl::PutOverride(grpc::ServerContext* ctx, const v1::PutOverrideRequest* req, v1::PutOverrideResponse* out) {
  if (grpc::Status size = CheckRequestSize(*req); !size.ok()) return size;
  CT_STORE_CHECK_CALL(ctx);
  return Reply(store_->PutOverride(req->record()), out->mutable_record());
}

grpc::Status StoreServiceImpl::ListOverrides(grpc::ServerContext* ctx, const v1::ListOverridesRequest* req,
                                             v1::ListOverridesResponse* out) {
  if (grpc::Status size = CheckRequestSize(*req); !size.ok()) return size;
  CT_STORE_CHECK_CALL(ctx);
  return ReplyList(store_->ListOverrides(req->decision_id()), out->mutable_overrides());
}

grpc::Status StoreServiceImpl::PutCommand(grpc::ServerContext* ctx, const v1::PutCommandRequest* req,
                                          v1::PutCommandResponse* out) {
  if (grpc::Status size = CheckRequestSize(*req); !size.ok()) return size;
  CT_STORE_CHECK_CALL(ctx);
  return Reply(store_->PutCommand(req->command()), out->mutable_command());
}

grpc::Status StoreServiceImpl::ListCommands(grpc::ServerContext* ctx, const v1::ListCommandsRequest* req,
                                            v1::ListCommandsResponse* out) {
  if (grpc::Status size = CheckRequestSize(*req); !size.ok()) return size;
  CT_STORE_CHECK_CALL(ctx);
  return ReplyList(store_->ListCommands(req->episode_id(), req->decision_id(), req->unresolved_only()), out->mutable_commands());
}

grpc::Status StoreServiceImpl::PutEpisodeReport(grpc::ServerContext* ctx, const v1::PutEpisodeReportRequest* req,
                                                v1::PutEpisodeReportResponse* out) {
  if (grpc::Status size = CheckRequestSize(*req); !size.ok()) return size;
  CT_STORE_CHECK_CALL(ctx);
  return Reply(store_->PutEpisodeReport(req->report()), out->mutable_report());
}

grpc::Status StoreServiceImpl::GetEpisodeReport(grpc::ServerContext* ctx, const v1::GetEpisodeReportRequest* req,
                                                v1::GetEpisodeReportResponse* out) {
  if (grpc::Status size = CheckRequestSize(*req); !size.ok()) return size;
  CT_STORE_CHECK_CALL(ctx);
  return Reply(store_->GetEpisodeReport(req->episode_id()), out->mutable_report());
}

#undef CT_STORE_CHECK_CALL

}  // namespace concepttree::services
