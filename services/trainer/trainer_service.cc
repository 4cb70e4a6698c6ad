#include "services/trainer/trainer_service.h"

#include "absl/strings/str_cat.h"
#include "services/common/rpc.h"

namespace concepttree::services {

// Long by design: one small lambda per backend call, listed together.
TrainerBackend MakeGrpcTrainerBackend(std::shared_ptr<v1::StoreService::StubInterface> store,
                                      std::shared_ptr<v1::ConceptService::StubInterface> concept_stub,
                                      std::shared_ptr<v1::PolicyService::StubInterface> policy, int dl) {
  TrainerBackend b;
  b.list_episodes = [store, dl](const std::string& task, const std::string& split)
      -> absl::StatusOr<std::vector<v1::Episode>> {
    v1::ListEpisodesRequest req;
    req.set_task(task);
    req.set_split(split);
    auto r = UnaryCall<v1::ListEpisodesResponse>(
        "store.ListEpisodes", dl,
        [&](grpc::ClientContext* c, v1::ListEpisodesResponse* out) { return store->ListEpisodes(c, req, out); });
    if (!r.ok()) return r.status();
    return std::vector<v1::Episode>(r->episodes().begin(), r->episodes().end());
  };
  b.get_episode = [store, dl](const std::string& id) -> absl::StatusOr<v1::Episode> {
    v1::GetEpisodeRequest req;
    req.set_episode_id(id);
    return UnaryCall<v1::Episode>("store.GetEpisode", dl,
                                  [&](grpc::ClientContext* c, v1::Episode* out) { return store->GetEpisode(c, req, out); });
  };
  b.list_frames = [store, dl](const std::string& id) -> absl::StatusOr<std::vector<v1::Frame>> {
    v1::ListFramesRequest req;
    req.set_episode_id(id);
    req.set_with_images(true);
    grpc::ClientContext ctx;
    SetDeadline(&ctx, dl * 6);
    auto reader = store->ListFrames(&ctx, req);
    std::vector<v1::Frame> out;
    absl::Status s = ReadStream<v1::Frame>("store.ListFrames", &ctx, reader.get(), [&](const v1::Frame& f) {
      out.push_back(f);
      return true;
    });
    if (!s.ok()) return s;
    return out;
  };
  b.list_labels = [store, dl](const std::string& id, const std::string& annotator)
      -> absl::StatusOr<std::vector<v1::Label>> {
    v1::ListLabelsRequest req;
    req.set_episode_id(id);
    req.set_annotator(annotator);
    auto r = UnaryCall<v1::ListLabelsResponse>(
        "store.ListLabels", dl * 3,
        [&](grpc::ClientContext* c, v1::ListLabelsResponse* out) { return store->ListLabels(c, req, out); });
    if (!r.ok()) return r.status();
    return std::vector<v1::Label>(r->labels().begin(), r->labels().end());
  };
  b.get_concept_set = [store, dl](const std::string& task) -> absl::StatusOr<v1::ConceptSet> {
    v1::ConceptSetRef req;
    req.set_task(task);
    return UnaryCall<v1::ConceptSet>(
        "store.GetConceptSet", dl,
        [&](grpc::ClientContext* c, v1::ConceptSet* out) { return store->GetConceptSet(c, req, out); });
  };
  b.get_skill_library = [store, dl](const std::string& task) -> absl::StatusOr<v1::SkillLibrary> {
    v1::GetSkillLibraryRequest req;
    req.set_task(task);
    return UnaryCall<v1::SkillLibrary>(
        "store.GetSkillLibrary", dl,
        [&](grpc::ClientContext* c, v1::SkillLibrary* out) { return store->GetSkillLibrary(c, req, out); });
  };
  b.get_features = [store, dl](const v1::GetFeaturesRequest& req) -> absl::StatusOr<v1::GetFeaturesResponse> {
    return UnaryCall<v1::GetFeaturesResponse>(
        "store.GetFeatures", dl * 3,
        [&](grpc::ClientContext* c, v1::GetFeaturesResponse* out) { return store->GetFeatures(c, req, out); });
  };
  b.put_features = [store, dl](const v1::PutFeaturesRequest& req) -> absl::Status {
    return UnaryCall<v1::PutFeaturesResponse>(
               "store.PutFeatures", dl * 3,
               [&](grpc::ClientContext* c, v1::PutFeaturesResponse* out) { return store->PutFeatures(c, req, out); })
        .status();
  };
  b.put_model = [store, dl](const v1::PutModelRequest& req) -> absl::StatusOr<v1::ModelInfo> {
    return UnaryCall<v1::ModelInfo>("store.PutModel", dl,
                                    [&](grpc::ClientContext* c, v1::ModelInfo* out) { return store->PutModel(c, req, out); });
  };
  b.activate = [store, concept_stub, policy, dl](const std::string& version) -> absl::StatusOr<v1::ModelInfo> {
    v1::ActivateModelRequest req;
    req.set_model_version(version);
    auto info = UnaryCall<v1::ModelInfo>(
        "store.ActivateModel", dl,
        [&](grpc::ClientContext* c, v1::ModelInfo* out) { return store->ActivateModel(c, req, out); });
    if (!info.ok()) return info.status();
    // The services also pick the new model up lazily; these calls make the switch immediate.
    v1::ReloadModelRequest cr;
    cr.set_task(info->task());
    auto c = UnaryCall<v1::LoadedModel>(
        "concept.ReloadModel", dl,
        [&](grpc::ClientContext* ctx, v1::LoadedModel* out) { return concept_stub->ReloadModel(ctx, cr, out); });
    if (!c.ok()) return c.status();
    v1::PolicyReloadRequest pr;
    pr.set_task(info->task());
    auto p = UnaryCall<v1::PolicyReloadResponse>(
        "policy.ReloadModel", dl,
        [&](grpc::ClientContext* ctx, v1::PolicyReloadResponse* out) { return policy->ReloadModel(ctx, pr, out); });
    if (!p.ok()) return p.status();
    return info;
  };
  b.list_models = [store, dl](const std::string& task) -> absl::StatusOr<std::vector<v1::ModelInfo>> {
    v1::ListModelsRequest req;
    req.set_task(task);
    auto r = UnaryCall<v1::ListModelsResponse>(
        "store.ListModels", dl,
        [&](grpc::ClientContext* c, v1::ListModelsResponse* out) { return store->ListModels(c, req, out); });
    if (!r.ok()) return r.status();
    return std::vector<v1::ModelInfo>(r->models().begin(), r->models().end());
  };
  return b;
}

grpc::Status TrainerServiceImpl::StartTraining(grpc::ServerContext*, const v1::StartTrainingRequest* req,
                                               v1::TrainingJob* out) {
  auto r = engine_->Start(*req);
  if (!r.ok()) return ToGrpcStatus(r.status());
  *out = std::move(*r);
  return grpc::Status::OK;
}

grpc::Status TrainerServiceImpl::WatchJob(grpc::ServerContext* ctx, const v1::WatchJobRequest* req,
                                          grpc::ServerWriter<v1::TrainingJob>* writer) {
  const absl::Status s = engine_->Watch(
      req->job_id(), [&](const v1::TrainingJob& j) { return writer->Write(j); },
      [&] { return ctx->IsCancelled(); });
  return ToGrpcStatus(s);
}

grpc::Status TrainerServiceImpl::CancelJob(grpc::ServerContext*, const v1::CancelJobRequest* req,
                                           v1::TrainingJob* out) {
  auto r = engine_->Cancel(req->job_id());
  if (!r.ok()) return ToGrpcStatus(r.status());
  *out = std::move(*r);
  return grpc::Status::OK;
}

grpc::Status TrainerServiceImpl::GetJob(grpc::ServerContext*, const v1::GetJobRequest* req, v1::TrainingJob* out) {
  auto r = engine_->Get(req->job_id());
  if (!r.ok()) return ToGrpcStatus(r.status());
  *out = std::move(*r);
  return grpc::Status::OK;
}

grpc::Status TrainerServiceImpl::ListModels(grpc::ServerContext*, const v1::TrainerListModelsRequest* req,
                                            v1::TrainerListModelsResponse* out) {
  auto r = engine_->ListModels(req->task());
  if (!r.ok()) return ToGrpcStatus(r.status());
  for (auto& m : *r) *out->add_models() = std::move(m);
  return grpc::Status::OK;
}

grpc::Status TrainerServiceImpl::Activate(grpc::ServerContext*, const v1::TrainerActivateRequest* req,
                                          v1::ModelInfo* out) {
  if (req->model_version().empty()) return ToGrpcStatus(absl::InvalidArgumentError("model_version is required"));
  auto r = engine_->Activate(req->model_version());
  if (!r.ok()) return ToGrpcStatus(r.status());
  *out = std::move(*r);
  return grpc::Status::OK;
}

}  // namespace concepttree::services
