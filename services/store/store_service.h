// concepttree.v1.StoreService over a store::Store: thin synchronous gRPC handlers.
// Each handler delegates to the Store (which validates its arguments and names the bad
// field), converts the absl::Status once (services/common ToGrpcStatus), and streams
// ListFrames / Audit as the Store produces them, stopping when the client goes away.
// A write's reply is sent only after the Store has committed it.
//
//   StoreServiceOptions so;
//   so.import_root = "/data/episodes";              // optional: confine ImportEpisode paths
//   StoreServiceImpl impl(store.get(), so);
//   ASSIGN_OR_RETURN(auto host, services::ServiceHost::BuildAndStart(server_options, {&impl}));
//
// Thread-safety: thread-safe (gRPC calls handlers from many threads; the Store serialises).
#pragma once

#include <string>

#include <grpcpp/grpcpp.h>

#include "common/store/store.h"
#include "concepttree/v1/store.grpc.pb.h"

namespace concepttree::services {

struct StoreServiceOptions {
  // When set, ImportEpisode only reads directories inside this one that hold no symbolic
  // link (PERMISSION_DENIED otherwise, one message for every such path, so a caller cannot
  // probe what exists outside): the path is on the store's machine, chosen by the caller.
  // store_service sets it by default (the database's directory).
  std::string import_root;
};

class StoreServiceImpl final : public v1::StoreService::Service {
 public:
  explicit StoreServiceImpl(store::Store* store, StoreServiceOptions options = {})
      : store_(store), options_(std::move(options)) {}

  grpc::Status PutConceptSet(grpc::ServerContext* ctx, const v1::PutConceptSetRequest* req,
                             v1::PutConceptSetResponse* out) override;
  grpc::Status FreezeConceptSet(grpc::ServerContext* ctx, const v1::FreezeConceptSetRequest* req, v1::FreezeConceptSetResponse* out) override;
  grpc::Status GetConceptSet(grpc::ServerContext* ctx, const v1::GetConceptSetRequest* req, v1::GetConceptSetResponse* out) override;
  grpc::Status ListConceptSets(grpc::ServerContext* ctx, const v1::ListConceptSetsRequest* req,
                               v1::ListConceptSetsResponse* out) override;
  grpc::Status PutSkillLibrary(grpc::ServerContext* ctx, const v1::PutSkillLibraryRequest* req, v1::PutSkillLibraryResponse* out) override;
  grpc::Status GetSkillLibrary(grpc::ServerContext* ctx, const v1::GetSkillLibraryRequest* req,
                               v1::GetSkillLibraryResponse* out) override;
  grpc::Status ListTasks(grpc::ServerContext* ctx, const v1::ListTasksRequest* req, v1::ListTasksResponse* out) override;

  grpc::Status ImportEpisode(grpc::ServerContext* ctx, const v1::ImportEpisodeRequest* req, v1::ImportEpisodeResponse* out) override;
  grpc::Status Backup(grpc::ServerContext* ctx, const v1::BackupRequest* req,
                      grpc::ServerWriter<v1::BackupResponse>* writer) override;
  grpc::Status CreateEpisode(grpc::ServerContext* ctx, const v1::CreateEpisodeRequest* req, v1::CreateEpisodeResponse* out) override;
  grpc::Status GetEpisode(grpc::ServerContext* ctx, const v1::GetEpisodeRequest* req, v1::GetEpisodeResponse* out) override;
  grpc::Status ListEpisodes(grpc::ServerContext* ctx, const v1::ListEpisodesRequest* req,
                            v1::ListEpisodesResponse* out) override;

  grpc::Status PutFrame(grpc::ServerContext* ctx, const v1::PutFrameRequest* req, v1::PutFrameResponse* out) override;
  grpc::Status GetFrame(grpc::ServerContext* ctx, const v1::GetFrameRequest* req, v1::GetFrameResponse* out) override;
  grpc::Status ListFrames(grpc::ServerContext* ctx, const v1::ListFramesRequest* req,
                          grpc::ServerWriter<v1::ListFramesResponse>* writer) override;

  grpc::Status PutLabels(grpc::ServerContext* ctx, const v1::PutLabelsRequest* req, v1::PutLabelsResponse* out) override;
  grpc::Status ListLabels(grpc::ServerContext* ctx, const v1::ListLabelsRequest* req,
                          v1::ListLabelsResponse* out) override;
  grpc::Status PutLabelAnswer(grpc::ServerContext* ctx, const v1::PutLabelAnswerRequest* req,
                              v1::PutLabelAnswerResponse* out) override;
  grpc::Status FindLabelAnswer(grpc::ServerContext* ctx, const v1::FindLabelAnswerRequest* req,
                               v1::FindLabelAnswerResponse* out) override;
  grpc::Status ListLabelAnswers(grpc::ServerContext* ctx, const v1::ListLabelAnswersRequest* req,
                                v1::ListLabelAnswersResponse* out) override;

  grpc::Status PutFeatures(grpc::ServerContext* ctx, const v1::PutFeaturesRequest* req,
                           v1::PutFeaturesResponse* out) override;
  grpc::Status GetFeatures(grpc::ServerContext* ctx, const v1::GetFeaturesRequest* req,
                           v1::GetFeaturesResponse* out) override;

  grpc::Status PutModel(grpc::ServerContext* ctx, const v1::PutModelRequest* req, v1::PutModelResponse* out) override;
  grpc::Status GetModel(grpc::ServerContext* ctx, const v1::GetModelRequest* req, v1::GetModelResponse* out) override;
  grpc::Status ListModels(grpc::ServerContext* ctx, const v1::ListModelsRequest* req,
                          v1::ListModelsResponse* out) override;
  grpc::Status ActivateModel(grpc::ServerContext* ctx, const v1::ActivateModelRequest* req,
                             v1::ActivateModelResponse* out) override;

  grpc::Status PutDecision(grpc::ServerContext* ctx, const v1::PutDecisionRequest* req, v1::PutDecisionResponse* out) override;
  grpc::Status GetDecision(grpc::ServerContext* ctx, const v1::GetDecisionRequest* req, v1::GetDecisionResponse* out) override;
  grpc::Status Audit(grpc::ServerContext* ctx, const v1::AuditRequest* req,
                     grpc::ServerWriter<v1::AuditResponse>* writer) override;
  grpc::Status PutIntervention(grpc::ServerContext* ctx, const v1::PutInterventionRequest* req, v1::PutInterventionResponse* out) override;
  grpc::Status ListInterventions(grpc::ServerContext* ctx, const v1::ListInterventionsRequest* req,
                                 v1::ListInterventionsResponse* out) override;
  grpc::Status PutCounterfactual(grpc::ServerContext* ctx, const v1::PutCounterfactualRequest* req,
                                 v1::PutCounterfactualResponse* out) override;
  grpc::Status ListCounterfactuals(grpc::ServerContext* ctx, const v1::ListCounterfactualsRequest* req,
                                   v1::ListCounterfactualsResponse* out) override;
  grpc::Status PutOverride(grpc::ServerContext* ctx, const v1::PutOverrideRequest* req, v1::PutOverrideResponse* out) override;
  grpc::Status ListOverrides(grpc::ServerContext* ctx, const v1::ListOverridesRequest* req,
                             v1::ListOverridesResponse* out) override;
  grpc::Status PutCommand(grpc::ServerContext* ctx, const v1::PutCommandRequest* req, v1::PutCommandResponse* out) override;
  grpc::Status ListCommands(grpc::ServerContext* ctx, const v1::ListCommandsRequest* req,
                            v1::ListCommandsResponse* out) override;
  grpc::Status PutEpisodeReport(grpc::ServerContext* ctx, const v1::PutEpisodeReportRequest* req,
                                v1::PutEpisodeReportResponse* out) override;
  grpc::Status GetEpisodeReport(grpc::ServerContext* ctx, const v1::GetEpisodeReportRequest* req,
                                v1::GetEpisodeReportResponse* out) override;

 private:
  store::Store* store_;
  StoreServiceOptions options_;
};

}  // namespace concepttree::services
