#include "services/common/access_policy.h"

#include <map>

#include "absl/strings/ascii.h"
#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"
#include "absl/strings/strip.h"
#include "common/util/identifier.h"

namespace concepttree::services {
namespace {

using R = Role;
const std::vector<Role> kRead = {R::kViewer, R::kOperator, R::kService};
const std::vector<Role> kAct = {R::kOperator};
const std::vector<Role> kWrite = {R::kOperator, R::kService};
const std::vector<Role> kRobot = {R::kController};

struct ServiceTable {
  const char *service;
  std::vector<std::pair<const char *, const std::vector<Role> *>> methods;
};

const std::vector<ServiceTable> &Tables() {
  static const std::vector<ServiceTable> t = {
      {"GatewayService",
       {{"ControllerSession", &kRobot},
        {"GetResult", &kRead},
        {"GetRunReport", &kRead},
        {"WatchEpisode", &kRead},
        {"ListRobots", &kRead},
        {"RunEpisode", &kAct},
        {"AbortEpisode", &kAct},
        {"Step", &kAct},
        {"Approve", &kAct},
        {"Override", &kAct},
        {"Pause", &kAct},
        {"Resume", &kAct},
        {"EStop", &kAct},
        {"ResetEStop", &kAct}}},
      {"LabelerService",
       {{"StartLabeling", &kAct}, {"CancelLabeling", &kAct}, {"WatchLabeling", &kRead}, {"GetLabeling", &kRead}}},
      {"IngestService", {{"StreamFrames", &kRobot}, {"GetLatestFrame", &kRead}, {"GetStats", &kRead}}},
      {"ConceptService",
       {{"Infer", &kRead}, {"InferBatch", &kRead}, {"GetLoadedModel", &kRead}, {"ReloadModel", &kWrite}}},
      {"PolicyService",
       {{"Predict", &kWrite},
        {"Explain", &kRead},
        {"Diagnose", &kRead},
        {"Counterfactual", &kRead},
        {"Export", &kRead},
        {"Intervene", &kAct},
        {"ResetEpisode", &kWrite},
        {"ReloadTree", &kWrite}}},
      {"StoreService",
       {{"PutConceptSet", &kWrite},
        {"FreezeConceptSet", &kWrite},
        {"GetConceptSet", &kRead},
        {"ListConceptSets", &kRead},
        {"PutSkillLibrary", &kWrite},
        {"GetSkillLibrary", &kRead},
        {"ListTasks", &kRead},
        {"ImportEpisode", &kWrite},
        {"CreateEpisode", &kWrite},
        {"GetEpisode", &kRead},
        {"ListEpisodes", &kRead},
        {"PutFrame", &kWrite},
        {"GetFrame", &kRead},
        {"ListFrames", &kRead},
        {"PutLabels", &kWrite},
        {"ListLabels", &kRead},
        {"PutLabelAnswer", &kWrite},
        {"FindLabelAnswer", &kRead},
        {"ListLabelAnswers", &kRead},
        {"PutFeatures", &kWrite},
        {"GetFeatures", &kRead},
        {"PutModel", &kWrite},
        {"GetModel", &kRead},
        {"ListModels", &kRead},
        {"ActivateModel", &kWrite},
        {"PutDecision", &kWrite},
        {"GetDecision", &kRead},
        {"Audit", &kRead},
        {"PutIntervention", &kWrite},
        {"ListInterventions", &kRead},
        {"PutCounterfactual", &kWrite},
        {"ListCounterfactuals", &kRead},
        {"PutOverride", &kWrite},
        {"ListOverrides", &kRead},
        {"PutCommand", &kWrite},
        {"ListCommands", &kRead},
        {"PutEpisodeReport", &kWrite},
        {"GetEpisodeReport", &kRead},
        // A copy of every row: not for viewers.
        {"Backup", &kWrite}}},
      {"TrainerService",
       {{"StartTraining", &kAct},
        {"WatchJob", &kRead},
        {"CancelJob", &kAct},
        {"GetJob", &kRead},
        {"DeployModel", &kAct}}},
  };
  return t;
}

const std::map<std::string, const std::vector<Role> *> &Table() {
  static const auto *m = [] {
    auto *out = new std::map<std::string, const std::vector<Role> *>;
    for (const auto &s : Tables())
      for (const auto &[method, roles] : s.methods)
        (*out)[absl::StrCat("/concepttree.v1.", s.service, "/", method)] = roles;
    return out;
  }();
  return *m;
}

}  // namespace

absl::string_view RoleName(Role r) {
  switch (r) {
    case Role::kViewer:
      return "viewer";
    case Role::kOperator:
      return "operator";
    case Role::kController:
      return "controller";
    case Role::kService:
      return "service";
  }
  return "unknown";
}

absl::StatusOr<Role> ParseRole(absl::string_view name) {
  for (Role r : {Role::kViewer, Role::kOperator, Role::kController, Role::kService})
    if (name == RoleName(r)) return r;
  return absl::InvalidArgumentError(
      absl::StrCat("role '", name, "' is not one of viewer, operator, controller, service"));
}

absl::StatusOr<PeerIdentity> IdentityFromSubject(absl::string_view subject) {
  std::string ou, cn;
  for (absl::string_view part : absl::StrSplit(subject, ',')) {
    part = absl::StripAsciiWhitespace(part);
    if (absl::ConsumePrefix(&part, "OU=")) ou = std::string(part);
    if (absl::ConsumePrefix(&part, "CN=")) cn = std::string(part);
  }
  if (ou.empty()) return absl::UnauthenticatedError("the certificate's subject has no OU (the peer's role)");
  if (cn.empty()) return absl::UnauthenticatedError("the certificate's subject has no CN (the peer's name)");
  auto role = ParseRole(ou);
  if (!role.ok()) return absl::UnauthenticatedError(absl::StrCat("the certificate's OU: ", role.status().message()));
  if (auto s = util::CheckIdentifier("the certificate's CN", cn); !s.ok())
    return absl::UnauthenticatedError(s.message());
  return PeerIdentity{*role, cn};
}

MethodAccess AccessFor(absl::string_view method) {
  if (absl::StartsWith(method, "/grpc.health.v1.Health/")) return {Access::kOpen, {}};
  if (absl::StartsWith(method, "/grpc.reflection.")) return {Access::kAuthenticated, {}};
  const auto it = Table().find(std::string(method));
  if (it == Table().end()) return {Access::kUnknownMethod, {}};
  return {Access::kRoles, *it->second};
}

bool RoleMayCall(const MethodAccess &access, Role role) {
  switch (access.access) {
    case Access::kOpen:
    case Access::kAuthenticated:
      return true;
    case Access::kUnknownMethod:
      return false;
    case Access::kRoles:
      for (Role r : access.roles)
        if (r == role) return true;
      return false;
  }
  return false;
}

std::vector<std::string> MethodsInAccessTable() {
  std::vector<std::string> out;
  for (const auto &[m, roles] : Table()) out.push_back(m);
  return out;
}

}  // namespace concepttree::services
