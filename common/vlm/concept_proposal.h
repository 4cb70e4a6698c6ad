// Candidate concepts for a task from an LLM (paper App. A.1): the versioned prompt gives the
// task, its skill library and expert sequence and the naming grammar's eight types in our own
// words, and asks for a JSON object {"concepts": [{"name": ..., "description": ...}, ...]}.
// Every candidate is checked against the grammar over the library's objects
// (concept_set/grammar.h); duplicates and names that fail are dropped with the reason, for the
// reviewer to see. An answer that is not that JSON, or keeps no candidate at all, is asked again
// once with the reason (ask.h), then the proposal fails — nothing is made up.
//
//   ProposalInput in{.task = "heat-bread", .skills = {...}, .expert_sequence = {...}};
//   absl::StatusOr<Proposal> p = ProposeConcepts(client, "gpt-4o", in, {}, {});
//   // p->file: a concept_set::ReviewFile to write for review
//
// Thread-safety: reentrant.
#pragma once

#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "common/concept_set/review_file.h"
#include "common/vlm/ask.h"
#include "common/vlm/chat_client.h"

namespace concepttree::vlm {

inline constexpr char kProposalPromptVersion[] = "ct-concepts-v1";

struct ProposalInput {
  std::string task;
  std::string description{};                   // optional: what the task is, in a sentence
  std::vector<std::string> skills{};           // the skill library, "verb(a, b)"
  std::vector<std::string> expert_sequence{};  // optional
};

struct ProposalPrompt {
  std::string version = kProposalPromptVersion;
  std::string system;
  std::string user;
};

// InvalidArgument for a library whose skills do not parse (ObjectsOfSkills).
absl::StatusOr<ProposalPrompt> BuildProposalPrompt(const ProposalInput& in);

// The candidates of one answer, checked: kept ones (with types) and dropped ones (with
// reasons). InvalidArgument when the answer is not {"concepts": [...]} of names or
// {"name", "description"} objects, or when no candidate passes.
absl::StatusOr<concept_set::ReviewFile> ParseProposalReply(const std::string& content, const ProposalInput& in);

struct Proposal {
  concept_set::ReviewFile file;  // proposal: model, prompt version, tokens, raw reply
  Asked asked;
};

absl::StatusOr<Proposal> ProposeConcepts(const ChatClient& client, const std::string& model, const ProposalInput& in,
                                         const RetryPolicy& policy, const AskHooks& hooks);

}  // namespace concepttree::vlm
