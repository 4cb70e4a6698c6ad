#include "common/vlm/concept_proposal.h"

#include <set>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "common/concept_set/grammar.h"
#include "common/util/status_macros.h"
#include "common/vlm/reply_json.h"

namespace concepttree::vlm {
namespace {

using concept_set::ReviewFile;
using nlohmann::json;

constexpr char kSystem[] =
    "You design the vocabulary of visual concepts a robot's high-level policy reasons with. Each concept is a "
    "yes/no statement about one side-camera image of the workspace that a person could settle by looking at that "
    "image alone, and that helps decide which skill the robot should run next. Name every concept in lower-case "
    "snake_case with exactly one of these shapes, where OBJ, A and B are object names taken from the skill library "
    "and PLACE is surface, counter or an object:\n"
    "1. visibility: OBJ_visible\n"
    "2. spatial relation: OBJ_on_surface, OBJ_on_counter, OBJ_on_PLACE, A_inside_B, A_above_B\n"
    "3. container state: OBJ_empty, OBJ_contains_liquid, OBJ_contains_dark_liquid\n"
    "4. object state: OBJ_upright, OBJ_tilted\n"
    "5. interaction (only when it is plain to see): A_pouring_to_B\n"
    "6. appliance state: OBJ_door_open\n"
    "7. object groups: any_object_on_PLACE, any_object_inside_B, object_on_PLACE, object_inside_B\n"
    "8. shape and colour (these categories only): round_COLOUR_object_on_PLACE, elongated_COLOUR_object_on_PLACE, "
    "small_COLOUR_box_on_PLACE, and the same with inside_B; COLOUR is optional and one of red, orange, yellow, "
    "green, blue, purple, pink, brown, black, white, grey, light, dark.\n"
    "Use no other shapes and no objects the skill library does not name. Give each concept once, with a short "
    "description of what makes it true. Answer with one JSON object and nothing else.";

std::string Listed(const std::vector<std::string>& items, const std::string& sep) { return absl::StrJoin(items, sep); }

}  // namespace

absl::StatusOr<ProposalPrompt> BuildProposalPrompt(const ProposalInput& in) {
  ASSIGN_OR_RETURN(const concept_set::ObjectVocabulary objects, concept_set::ObjectsOfSkills(in.skills));
  ProposalPrompt p;
  p.system = kSystem;
  p.user = absl::StrCat("Task: ", in.task, in.description.empty() ? "" : " - " + in.description, "\n",
                        "Skill library: ", Listed(in.skills, "; "), "\n",
                        in.expert_sequence.empty() ? "" : "Expert sequence: " + Listed(in.expert_sequence, " -> ") + "\n",
                        "Objects: ", absl::StrJoin(objects, ", "), "\n",
                        "Propose the concepts that tell apart the situations in which each skill of the sequence is the "
                        "right next step. Reply as {\"concepts\": [{\"name\": \"...\", \"description\": \"...\"}, ...]}.");
  return p;
}

absl::StatusOr<ReviewFile> ParseProposalReply(const std::string& content, const ProposalInput& in) {
  ASSIGN_OR_RETURN(const concept_set::ObjectVocabulary objects, concept_set::ObjectsOfSkills(in.skills));
  ASSIGN_OR_RETURN(const json j, ParseReplyObject(content));
  const auto list = j.find("concepts");
  if (list == j.end() || !list->is_array())
    return absl::InvalidArgumentError("the reply has no array 'concepts'");
  ReviewFile f;
  f.task = in.task;
  f.objects.assign(objects.begin(), objects.end());
  std::set<std::string> seen;
  for (size_t i = 0; i < list->size(); ++i) {
    const json& c = (*list)[i];
    std::string name, description;
    if (c.is_string()) {
      name = c.get<std::string>();
    } else if (c.is_object() && c.contains("name") && c["name"].is_string()) {
      name = c["name"].get<std::string>();
      if (c.contains("description") && c["description"].is_string()) description = c["description"].get<std::string>();
    } else {
      return absl::InvalidArgumentError(absl::StrCat("concepts[", i, "] is neither a name nor an object with 'name'"));
    }
    if (name.size() > 120) name = name.substr(0, 120);
    if (description.size() > concept_set::kMaxDescriptionBytes)
      description = description.substr(0, concept_set::kMaxDescriptionBytes);
    if (!seen.insert(name).second) {
      f.dropped.push_back({name, "a duplicate"});
      continue;
    }
    absl::StatusOr<concept_set::ConceptType> t = concept_set::ClassifyConcept(name, objects);
    if (!t.ok()) {
      f.dropped.push_back({name, std::string(t.status().message())});
      continue;
    }
    if (f.concepts.size() >= static_cast<size_t>(concept_set::kMaxConcepts)) {
      f.dropped.push_back({name, absl::StrCat("more than ", concept_set::kMaxConcepts, " concepts")});
      continue;
    }
    f.concepts.push_back({name, description, "", std::string(concept_set::ConceptTypeName(*t))});
  }
  if (f.concepts.empty())
    return absl::InvalidArgumentError(absl::StrCat(
        "none of the ", list->size(), " candidates fits the naming grammar over the library's objects",
        f.dropped.empty() ? "" : absl::StrCat(" (first: ", f.dropped.front().reason, ")")));
  return f;
}

absl::StatusOr<Proposal> ProposeConcepts(const ChatClient& client, const std::string& model, const ProposalInput& in,
                                         const RetryPolicy& policy, const AskHooks& hooks) {
  ASSIGN_OR_RETURN(const ProposalPrompt prompt, BuildProposalPrompt(in));
  Proposal p;
  AskHooks h = hooks;
  h.max_tokens = std::max(h.max_tokens, 4096);
  p.asked = AskChecked(
      client, model, {{"system", prompt.system, ""}, {"user", prompt.user, ""}}, policy,
      [&](const std::string& content) {
        absl::StatusOr<ReviewFile> f = ParseProposalReply(content, in);
        if (f.ok()) p.file = *std::move(f);
        return f.status();
      },
      "Reply again with only the JSON object {\"concepts\": [...]}, every name in one of the eight shapes.", h);
  if (!p.asked.status.ok()) return p.asked.status;
  p.file.proposal = {{"endpoint", client.endpoint().base_url},
                     {"model", p.asked.model},
                     {"prompt_version", prompt.version},
                     {"requests", p.asked.requests},
                     {"prompt_tokens", p.asked.prompt_tokens},
                     {"completion_tokens", p.asked.completion_tokens},
                     {"raw_reply", p.asked.raw_reply}};
  return p;
}

}  // namespace concepttree::vlm
