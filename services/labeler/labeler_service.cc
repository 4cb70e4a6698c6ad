#include "services/labeler/labeler_service.h"

#include "common/util/status_macros.h"
#include "services/common/request_limits.h"
#include "services/common/rpc.h"

namespace concepttree::services {

// Long by design: one small lambda per backend call, listed together.
LabelerBackend MakeGrpcLabelerBackend(std::shared_ptr<v1::StoreService::StubInterface> store, int dl) {
  using Stub = v1::StoreService::StubInterface;
  LabelerBackend b;
  b.get_concept_set = [store, dl](const std::string& task) -> absl::StatusOr<v1::ConceptSet> {
    v1::GetConceptSetRequest req;
    req.set_task(task);
    ASSIGN_OR_RETURN(v1::GetConceptSetResponse r, Call("store.GetConceptSet", dl, *store, &Stub::GetConceptSet, req));
    return r.concept_set();
  };
  b.list_episodes = [store, dl](const std::string& task) -> absl::StatusOr<std::vector<v1::Episode>> {
    v1::ListEpisodesRequest req;
    req.set_task(task);
    ASSIGN_OR_RETURN(v1::ListEpisodesResponse r, Call("store.ListEpisodes", dl, *store, &Stub::ListEpisodes, req));
    return std::vector<v1::Episode>(r.episodes().begin(), r.episodes().end());
  };
  b.get_episode = [store, dl](const std::string& id) -> absl::StatusOr<v1::Episode> {
    v1::GetEpisodeRequest req;
    req.set_episode_id(id);
    ASSIGN_OR_RETURN(v1::GetEpisodeResponse r, Call("store.GetEpisode", dl, *store, &Stub::GetEpisode, req));
    return r.episode();
  };
  b.decision_frames = [store, dl](const std::string& id) -> absl::StatusOr<std::vector<v1::Frame>> {
    v1::ListFramesRequest req;
    req.set_episode_id(id);
    req.set_with_images(true);
    req.set_decision_frames_only(true);
    grpc::ClientContext ctx;
    SetDeadline(&ctx, dl * 6);
    auto reader = store->ListFrames(&ctx, req);
    std::vector<v1::Frame> out;
    RETURN_IF_ERROR(ReadStream<v1::ListFramesResponse>("store.ListFrames", &ctx, reader.get(),
                                                       [&](const v1::ListFramesResponse& f) {
                                                         out.push_back(f.frame());
                                                         return true;
                                                       }));
    return out;
  };
  b.list_answers = [store, dl](const std::string& id, const std::string& annotator)
      -> absl::StatusOr<std::vector<v1::LabelAnswer>> {
    v1::ListLabelAnswersRequest req;
    req.set_episode_id(id);
    req.set_annotator(annotator);
    ASSIGN_OR_RETURN(v1::ListLabelAnswersResponse r, Call("store.ListLabelAnswers", dl, *store, &Stub::ListLabelAnswers, req));
    return std::vector<v1::LabelAnswer>(r.answers().begin(), r.answers().end());
  };
  b.find_answer = [store, dl](const v1::FindLabelAnswerRequest& req) -> absl::StatusOr<std::optional<v1::LabelAnswer>> {
    ASSIGN_OR_RETURN(v1::FindLabelAnswerResponse r, Call("store.FindLabelAnswer", dl, *store, &Stub::FindLabelAnswer, req));
    if (!r.has_answer()) return std::nullopt;
    return r.answer();
  };
  b.put_answer = [store, dl](const v1::LabelAnswer& a) -> absl::StatusOr<v1::LabelAnswer> {
    v1::PutLabelAnswerRequest req;
    *req.mutable_answer() = a;
    ASSIGN_OR_RETURN(v1::PutLabelAnswerResponse r, Call("store.PutLabelAnswer", dl, *store, &Stub::PutLabelAnswer, req));
    return r.answer();
  };
  return b;
}

grpc::Status LabelerServiceImpl::StartLabeling(grpc::ServerContext*, const v1::StartLabelingRequest* req,
                                               v1::StartLabelingResponse* out) {
  if (grpc::Status size = CheckRequestSize(*req); !size.ok()) return size;
  auto r = engine_->Start(*req);
  if (!r.ok()) return ToGrpcStatus(r.status());
  *out->mutable_job() = std::move(*r);
  return grpc::Status::OK;
}

grpc::Status LabelerServiceImpl::WatchLabeling(grpc::ServerContext* ctx, const v1::WatchLabelingRequest* req,
                                               grpc::ServerWriter<v1::WatchLabelingResponse>* writer) {
  if (grpc::Status size = CheckRequestSize(*req); !size.ok()) return size;
  return ToGrpcStatus(engine_->Watch(
      req->job_id(),
      [&](const v1::LabelingJob& j) {
        v1::WatchLabelingResponse item;
        *item.mutable_job() = j;
        return writer->Write(item);
      },
      [&] { return ctx->IsCancelled(); }));
}

grpc::Status LabelerServiceImpl::GetLabeling(grpc::ServerContext*, const v1::GetLabelingRequest* req,
                                             v1::GetLabelingResponse* out) {
  if (grpc::Status size = CheckRequestSize(*req); !size.ok()) return size;
  auto r = engine_->Get(req->job_id());
  if (!r.ok()) return ToGrpcStatus(r.status());
  *out->mutable_job() = std::move(*r);
  return grpc::Status::OK;
}

grpc::Status LabelerServiceImpl::CancelLabeling(grpc::ServerContext*, const v1::CancelLabelingRequest* req,
                                                v1::CancelLabelingResponse* out) {
  if (grpc::Status size = CheckRequestSize(*req); !size.ok()) return size;
  auto r = engine_->Cancel(req->job_id());
  if (!r.ok()) return ToGrpcStatus(r.status());
  *out->mutable_job() = std::move(*r);
  return grpc::Status::OK;
}

}  // namespace concepttree::services
