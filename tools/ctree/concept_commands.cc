// ctree concepts propose | validate | freeze | list: a task's concept set from an LLM's
// candidates through a person's review to a frozen, versioned set in the store (paper App. A.1;
// common/concept_set/review_file.h for the file the reviewer edits).
//
//   ctree concepts propose --task T --endpoint URL --model M [--out FILE]  # candidates -> FILE
//   $EDITOR FILE                                                            # the review
//   ctree concepts validate FILE                                            # the grammar's checks
//   ctree concepts freeze FILE                                              # a new frozen version
#include <cstdio>
#include <filesystem>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "common/concept_set/review_file.h"
#include "common/util/csv.h"
#include "common/util/status_macros.h"
#include "common/vlm/concept_proposal.h"
#include "concepttree/v1/store.grpc.pb.h"
#include "services/common/rpc.h"
#include "tools/ctree/client.h"
#include "tools/ctree/command.h"

namespace concepttree::cli {
namespace {

using services::Call;
using services::MakeChannel;
using Store = v1::StoreService::StubInterface;

absl::StatusOr<std::string> OneFile(Args& a, const std::string& cmd) {
  if (a.positional().size() != 1) return absl::InvalidArgumentError(absl::StrCat("give one file: ctree concepts ", cmd, " FILE"));
  return a.positional()[0];
}

void PrintSet(const concept_set::ReviewFile& f) {
  for (const concept_set::ReviewedConcept& c : f.concepts)
    std::printf("  %-40s %-18s %s\n", c.name.c_str(), c.type.c_str(),
                c.exception.empty() ? c.description.c_str() : ("kept: " + c.exception).c_str());
}

absl::StatusOr<concept_set::ReviewFile> ReadValidated(const std::string& path) {
  ASSIGN_OR_RETURN(const std::string text, util::ReadFile(path));
  ASSIGN_OR_RETURN(concept_set::ReviewFile f, concept_set::ParseReviewFile(text, path));
  RETURN_IF_ERROR(concept_set::ValidateReviewFile(f));
  return f;
}

absl::Status Propose(Args& a) {
  ASSIGN_OR_RETURN(StackAddresses addr, AddressesFromFlags(a));
  const int dl = ClientDeadline(a);
  vlm::ProposalInput in;
  ASSIGN_OR_RETURN(in.task, a.Required("task"));
  ASSIGN_OR_RETURN(const std::string endpoint, a.Required("endpoint"));
  ASSIGN_OR_RETURN(const std::string model, a.Required("model"));
  ASSIGN_OR_RETURN(const std::string key, ApiKeyFromFlags(a));
  in.description = a.Get("description", "");
  const std::string out = a.Get("out", absl::StrCat("concepts-", in.task, ".json"));
  const bool force = a.Bool("force");
  RETURN_IF_ERROR(a.CheckAllUsed());
  RETURN_IF_ERROR(vlm::ValidateBaseUrl(endpoint));
  std::error_code ec;
  if (!force && std::filesystem::exists(out, ec))
    return absl::AlreadyExistsError(absl::StrCat(out, " exists (a review may be in it): --out another file or --force"));

  auto store = v1::StoreService::NewStub(MakeChannel(addr.store));
  v1::GetSkillLibraryRequest sl;
  sl.set_task(in.task);
  ASSIGN_OR_RETURN(v1::GetSkillLibraryResponse lib, Call("store.GetSkillLibrary", dl, *store, &Store::GetSkillLibrary, sl));
  for (const v1::Skill& s : lib.library().skills()) in.skills.push_back(s.name());
  in.expert_sequence.assign(lib.library().expert_sequence().begin(), lib.library().expert_sequence().end());

  vlm::ChatClient client({.base_url = endpoint, .api_key = key});
  std::atomic<bool> json_mode{true};
  vlm::AskHooks hooks;
  hooks.json_mode = &json_mode;
  ASSIGN_OR_RETURN(vlm::Proposal p, vlm::ProposeConcepts(client, model, in, {}, hooks));
  RETURN_IF_ERROR(util::WriteFile(out, concept_set::FormatReviewFile(p.file)));
  std::printf("%s: %zu candidate concepts for %s (%zu dropped), %d request(s), %lld + %lld tokens\n", out.c_str(),
              p.file.concepts.size(), in.task.c_str(), p.file.dropped.size(), p.asked.requests,
              static_cast<long long>(p.asked.prompt_tokens), static_cast<long long>(p.asked.completion_tokens));
  PrintSet(p.file);
  for (const concept_set::DroppedConcept& d : p.file.dropped)
    std::printf("  dropped %s: %s\n", d.name.c_str(), d.reason.c_str());
  std::printf("review: keep what is visible in the side camera, relevant to choosing a skill, binary and not\n"
              "redundant; then `ctree concepts validate %s` and `ctree concepts freeze %s`\n",
              out.c_str(), out.c_str());
  return absl::OkStatus();
}

absl::Status Validate(Args& a) {
  ASSIGN_OR_RETURN(const std::string path, OneFile(a, "validate"));
  RETURN_IF_ERROR(a.CheckAllUsed());
  ASSIGN_OR_RETURN(const concept_set::ReviewFile f, ReadValidated(path));
  std::printf("%s: task %s, %zu concepts over %zu objects, valid\n", path.c_str(), f.task.c_str(), f.concepts.size(),
              f.objects.size());
  PrintSet(f);
  return absl::OkStatus();
}

bool SameConcepts(const v1::ConceptSet& stored, const concept_set::ReviewFile& f) {
  if (stored.concepts_size() != static_cast<int>(f.concepts.size())) return false;
  for (int i = 0; i < stored.concepts_size(); ++i) {
    const auto& c = f.concepts[static_cast<size_t>(i)];
    if (stored.concepts(i).name() != c.name || stored.concepts(i).description() != c.description) return false;
  }
  return true;
}

absl::Status Freeze(Args& a) {
  ASSIGN_OR_RETURN(StackAddresses addr, AddressesFromFlags(a));
  const int dl = ClientDeadline(a);
  ASSIGN_OR_RETURN(const std::string path, OneFile(a, "freeze"));
  RETURN_IF_ERROR(a.CheckAllUsed());
  ASSIGN_OR_RETURN(const concept_set::ReviewFile f, ReadValidated(path));
  auto store = v1::StoreService::NewStub(MakeChannel(addr.store));
  v1::ListConceptSetsRequest lr;
  lr.set_task(f.task);
  ASSIGN_OR_RETURN(v1::ListConceptSetsResponse sets, Call("store.ListConceptSets", dl, *store, &Store::ListConceptSets, lr));
  if (sets.concept_sets_size() > 0) {
    const v1::ConceptSet& latest = sets.concept_sets(sets.concept_sets_size() - 1);
    if (latest.frozen() && SameConcepts(latest, f)) {
      std::printf("task %s: these %zu concepts are already frozen as version %d\n", f.task.c_str(), f.concepts.size(),
                  latest.version());
      return absl::OkStatus();
    }
  }
  v1::PutConceptSetRequest put;
  v1::ConceptSet* set = put.mutable_concept_set();
  set->set_task(f.task);
  set->set_frozen(true);
  for (const concept_set::ReviewedConcept& c : f.concepts) {
    v1::Concept* out = set->add_concepts();
    out->set_name(c.name);
    out->set_description(c.description);
  }
  ASSIGN_OR_RETURN(v1::PutConceptSetResponse r, Call("store.PutConceptSet", dl, *store, &Store::PutConceptSet, put));
  std::printf("task %s: concept set version %d frozen (%d concepts); models trained from now on record it\n",
              f.task.c_str(), r.concept_set().version(), r.concept_set().concepts_size());
  return absl::OkStatus();
}

absl::Status List(Args& a) {
  ASSIGN_OR_RETURN(StackAddresses addr, AddressesFromFlags(a));
  const int dl = ClientDeadline(a);
  v1::ListConceptSetsRequest lr;
  ASSIGN_OR_RETURN(std::string task, a.Required("task"));
  lr.set_task(task);
  RETURN_IF_ERROR(a.CheckAllUsed());
  auto store = v1::StoreService::NewStub(MakeChannel(addr.store));
  ASSIGN_OR_RETURN(v1::ListConceptSetsResponse sets, Call("store.ListConceptSets", dl, *store, &Store::ListConceptSets, lr));
  if (sets.concept_sets().empty()) std::printf("task %s has no concept set\n", lr.task().c_str());
  for (const v1::ConceptSet& s : sets.concept_sets()) {
    std::vector<std::string> names;
    for (const v1::Concept& c : s.concepts()) names.push_back(c.name());
    std::printf("v%-3d %-7s %2d concepts: %s\n", s.version(), s.frozen() ? "frozen" : "draft", s.concepts_size(),
                absl::StrJoin(names, ", ").c_str());
  }
  return absl::OkStatus();
}

const char* const kAddr = kStoreAddressHelp;

std::vector<Command> ConceptCommands() {
  return {
      {"concepts", "propose", "candidate concepts for a task's skill library from an LLM, to a file for review",
       std::string("usage: ctree concepts propose --task T --endpoint URL --model M [--api-key-file FILE]\n"
                   "                              [--description TEXT] [--out FILE] [--force]\n"
                   "  Asks an OpenAI-compatible chat endpoint (the key: OPENAI_API_KEY or --api-key-file) for\n"
                   "  concepts in the naming grammar (docs/LABELING.md), drops names outside it or with objects\n"
                   "  the skill library does not name (with the reason), and writes --out (default\n"
                   "  concepts-T.json; an existing file is kept unless --force).\n") + kAddr,
       {"force"}, Propose},
      {"concepts", "validate", "check a concept-set review file against the naming grammar",
       "usage: ctree concepts validate FILE\n  Every problem is listed; exit status 1 if there is any.\n", {}, Validate},
      {"concepts", "freeze", "store a reviewed concept-set file as the task's next frozen version",
       std::string("usage: ctree concepts freeze FILE\n"
                   "  Validates FILE, then stores its concepts as a new frozen version (the latest frozen\n"
                   "  version when it holds the same concepts). Frozen sets never change.\n") + kAddr,
       {}, Freeze},
      {"concepts", "list", "a task's concept-set versions",
       std::string("usage: ctree concepts list --task T\n") + kAddr, {}, List},
  };
}

}  // namespace

CT_REGISTER_COMMANDS(ConceptCommands);

}  // namespace concepttree::cli
