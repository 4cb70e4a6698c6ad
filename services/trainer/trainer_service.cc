#include "services/trainer/trainer_service.h"

#include "absl/strings/str_cat.h"
#include "common/util/status_macros.h"
#include "services/common/request_limits.h"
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
    auto r = Call("store.ListEpisodes", dl, *store, &v1::StoreService::StubInterface::ListEpisodes, req);
    if (!r.ok()) return r.status();
    return std::vector<v1::Episode>(r->episodes().begin(), r->episodes().end());
  };
  b.get_episode = [store, dl](const std::string& id) -> absl::StatusOr<v1::Episode> {
    v1::GetEpisodeRequest req;
    req.set_episode_id(id);
    ASSIGN_OR_RETURN(v1::GetEpisodeResponse r,
                     Call("store.GetEpisode", dl, *store, &v1::StoreService::StubInterface::GetEpisode, req));
    return r.episode();
  };
  b.list_frames = [store, dl](const std::string& id) -> absl::StatusOr<std::vector<v1::Frame>> {
    v1::ListFramesRequest req;
    req.set_episode_id(id);
    req.set_with_images(true);
    grpc::ClientContext ctx;
    SetDeadline(&ctx, dl * 6);
    auto reader = store->ListFrames(&ctx, req);
    std::vector<v1::Frame> out;
    absl::Status s = ReadStream<v1::ListFramesResponse>("store.ListFrames", &ctx, reader.get(), [&](const v1::ListFramesResponse& f) {
      out.push_back(f.frame());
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
    auto r = Call("store.ListLabels", dl * 3, *store, &v1::StoreService::StubInterface::ListLabels, req);
    if (!r.ok()) return r.status();
    return std::vector<v1::Label>(r->labels().begin(), r->labels().end());
  };
  b.get_concept_set = [store, dl](const std::string& task) -> absl::StatusOr<v1::ConceptSet> {
    v1::GetConceptSetRequest req;
    req.set_task(task);
    ASSIGN_OR_RETURN(v1::GetConceptSetResponse r, Call("store.GetConceptSet", dl, *store, &v1::StoreService::StubInterface::GetConceptSet, req));
    return r.concept_set();
  };
  b.get_skill_library = [store, dl](const std::string& task) -> absl::StatusOr<v1::SkillLibrary> {
    v1::GetSkillLibraryRequest req;
    req.set_task(task);
    ASSIGN_OR_RETURN(v1::GetSkillLibraryResponse r, Call("store.GetSkillLibrary", dl, *store, &v1::StoreService::StubInterface::GetSkillLibrary, req));
    return r.library();
  };
  b.get_features = [store, dl](const v1::GetFeaturesRequest& req) -> absl::StatusOr<v1::GetFeaturesResponse> {
    return Call("store.GetFeatures", dl * 3, *store, &v1::StoreService::StubInterface::GetFeatures, req);
  };
  b.put_features = [store, dl](const v1::PutFeaturesRequest& req) -> absl::Status {
    return Call("store.PutFeatures", dl * 3, *store, &v1::StoreService::StubInterface::PutFeatures, req)
        .status();
  };
  b.put_model = [store, dl](const v1::PutModelRequest& req) -> absl::StatusOr<v1::ModelInfo> {
    ASSIGN_OR_RETURN(v1::PutModelResponse r, Call("store.PutModel", dl, *store, &v1::StoreService::StubInterface::PutModel, req));
    return r.model();
  };
  b.activate = [store, concept_stub, policy, dl](const std::string& version) -> absl::StatusOr<v1::ModelInfo> {
    v1::ActivateModelRequest req;
    req.set_model_version(version);
    auto activated = Call("store.ActivateModel", dl, *store, &v1::StoreService::StubInterface::ActivateModel, req);
    if (!activated.ok()) return activated.status();
    const v1::ModelInfo* info = &activated->model();
    // The services also pick the new model up lazily; these calls make the switch immediate.
    v1::ReloadModelRequest cr;
    cr.set_task(info->task());
    auto c = Call("concept.ReloadModel", dl, *concept_stub, &v1::ConceptService::StubInterface::ReloadModel, cr);
    if (!c.ok()) return c.status();
    v1::ReloadTreeRequest pr;
    pr.set_task(info->task());
    auto p = Call("policy.ReloadTree", dl, *policy, &v1::PolicyService::StubInterface::ReloadTree, pr);
    if (!p.ok()) return p.status();
    return *info;
  };
  return b;
}

grpc::Status TrainerServiceImpl::StartTraining(grpc::ServerContext*, const v1::StartTrainingRequest* req,
                                               v1::StartTrainingResponse* out) {
  if (grpc::Status size = CheckRequestSize(*req); !size.ok()) return size;
  auto r = engine_->Start(*req);
  if (!r.ok()) return ToGrpcStatus(r.status());
  *out->mutable_job() = std::move(*r);
  return grpc::Status::OK;
}

grpc::Status TrainerServiceImpl::WatchJob(grpc::ServerContext* ctx, const v1::WatchJobRequest* req,
                                          grpc::ServerWriter<v1::WatchJobResponse>* writer) {
  if (grpc::Status size = CheckRequestSize(*req); !size.ok()) return size;
  const absl::Status s = engine_->Watch(
      req->job_id(),
      [&](const v1::TrainingJob& j) {
        v1::WatchJobResponse item;
        *item.mutable_job() = j;
        return writer->Write(item);
      },
      [&] { return ctx->IsCancelled(); });
  return ToGrpcStatus(s);
}

grpc::Status TrainerServiceImpl::CancelJob(grpc::ServerContext*, const v1::CancelJobRequest* req,
                                           v1::CancelJobResponse* out) {
  if (grpc::Status size = CheckRequestSize(*req); !size.ok()) return size;
  auto r = engine_->Cancel(req->job_id());
  if (!r.ok()) return ToGrpcStatus(r.status());
  *out->mutable_job() = std::move(*r);
  return grpc::Status::OK;
}

grpc::Status TrainerServiceImpl::GetJob(grpc::ServerContext*, const v1::GetJobRequest* req, v1::GetJobResponse* out) {
  if (grpc::Status size = CheckRequestSize(*req); !size.ok()) return size;
  auto r = engine_->Get(req->job_id());
  if (!r.ok()) return ToGrpcStatus(r.status());
  *out->mutable_job() = std::move(*r);
  return grpc::Status::OK;
}

grpc::Status TrainerServiceImpl::DeployModel(grpc::ServerContext*, const v1::DeployModelRequest* req,
                                          v1::DeployModelResponse* out) {
  if (grpc::Status size = CheckRequestSize(*req); !size.ok()) return size;
  if (req->model_version().empty()) return ToGrpcStatus(absl::InvalidArgumentError("model_version is required"));
  auto r = engine_->Activate(req->model_version());
  if (!r.ok()) return ToGrpcStatus(r.status());
  *out->mutable_model() = std::move(*r);
  return grpc::Status::OK;
}

}  // namespace concepttree::services
