// ctree counterfactual DECISION --skill S [--keep] | --list: what would have to be true of
// the scene for a stored decision to choose another skill (PolicyService.Counterfactual), and
// the ones stored with the decision (StoreService.PutCounterfactual / ListCounterfactuals).
#include <cstdio>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "common/util/status_macros.h"
#include "concepttree/v1/policy.grpc.pb.h"
#include "concepttree/v1/store.grpc.pb.h"
#include "services/common/rpc.h"
#include "tools/ctree/client.h"
#include "tools/ctree/command.h"

namespace concepttree::cli {
namespace {

using services::Call;
using services::MakeChannel;

void Print(const v1::Counterfactual& c, const std::string& predicted) {
  if (c.edits_size() == 0) {
    std::printf("decision %s already chose %s: nothing would have to change\n", c.decision_id().c_str(),
                c.skill().c_str());
    return;
  }
  std::printf("decision %s chose %s; for %s the concept layer would have to read %d concept%s otherwise "
              "(total change %.4f):\n",
              c.decision_id().c_str(), predicted.c_str(), c.skill().c_str(), c.edits_size(),
              c.edits_size() == 1 ? "" : "s", c.total_change());
  for (const v1::ConceptEdit& e : c.edits())
    std::printf("  %s%-34s %.4f -> %.4f\n", e.copy() == v1::CONCEPT_COPY_HISTORY ? "prev_" : "", e.concept_name().c_str(),
                e.before(), e.value());
  std::printf("  path: ");
  for (const v1::PathStep& s : c.path().steps())
    std::printf("%s%s %s %.4f, ", s.copy() == v1::CONCEPT_COPY_HISTORY ? "prev_" : "", s.concept_name().c_str(),
                s.branch() == v1::BRANCH_LEFT ? "<=" : ">", s.threshold());
  std::printf("leaf %d -> %s\n", c.path().leaf(), c.skill().c_str());
}

absl::Status List(const StackAddresses& addr, int dl, const std::string& id) {
  auto store = v1::StoreService::NewStub(MakeChannel(addr.store));
  v1::ListCounterfactualsRequest req;
  req.set_decision_id(id);
  ASSIGN_OR_RETURN(v1::ListCounterfactualsResponse r, Call("store.ListCounterfactuals", dl, *store,
                                                           &v1::StoreService::StubInterface::ListCounterfactuals, req));
  std::printf("%d counterfactual(s) stored with decision %s\n", r.counterfactuals_size(), id.c_str());
  for (const v1::Counterfactual& c : r.counterfactuals()) {
    std::printf("%s  ", c.counterfactual_id().c_str());
    Print(c, "its skill");
  }
  return absl::OkStatus();
}

absl::Status Counterfactual(Args& a) {
  ASSIGN_OR_RETURN(StackAddresses addr, AddressesFromFlags(a));
  const int dl = ClientDeadline(a);
  const std::string skill = a.Get("skill", "");
  const bool keep = a.Bool("keep"), list = a.Bool("list");
  RETURN_IF_ERROR(a.CheckAllUsed());
  ASSIGN_OR_RETURN(std::string id, OneId(a, "counterfactual"));
  if (list) {
    if (!skill.empty() || keep) return absl::InvalidArgumentError("--list takes no --skill or --keep");
    return List(addr, dl, id);
  }
  if (skill.empty()) return absl::InvalidArgumentError("give --skill SKILL (a skill of the model's library), or --list");
  auto policy = v1::PolicyService::NewStub(MakeChannel(addr.policy));
  v1::CounterfactualRequest req;
  req.set_decision_id(id);
  req.set_skill(skill);
  ASSIGN_OR_RETURN(v1::CounterfactualResponse r, Call("policy.Counterfactual", dl, *policy,
                                                      &v1::PolicyService::StubInterface::Counterfactual, req));
  Print(r.counterfactual(), r.predicted_skill());
  if (!keep) return absl::OkStatus();
  auto st = v1::StoreService::NewStub(MakeChannel(addr.store));
  v1::PutCounterfactualRequest put;
  *put.mutable_counterfactual() = r.counterfactual();
  ASSIGN_OR_RETURN(v1::PutCounterfactualResponse stored, Call("store.PutCounterfactual", dl, *st,
                                                              &v1::StoreService::StubInterface::PutCounterfactual, put));
  std::printf("stored as counterfactual %s with decision %s\n", stored.counterfactual().counterfactual_id().c_str(),
              id.c_str());
  return absl::OkStatus();
}

std::vector<Command> CounterfactualCommands() {
  return {{"counterfactual", "",
           "what would have to be true for a stored decision to choose a given skill (fewest concept edits)",
           "usage: ctree counterfactual DECISION --skill SKILL [--keep]    (--keep: store it with the decision)\n"
           "       ctree counterfactual DECISION --list                      (the ones stored with it)\n"
           "  Addresses as for `ctree explain` (--data DIR, or --policy/--store ADDR); --deadline-ms N.\n",
           {"keep", "list"},
           Counterfactual}};
}

}  // namespace

CT_REGISTER_COMMANDS(CounterfactualCommands);

}  // namespace concepttree::cli
