#include "common/concept_set/review_file.h"

#include <set>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "common/concept_set/grammar.h"

namespace concepttree::concept_set {
namespace {

using nlohmann::json;

absl::Status Unknown(const json& object, const std::set<std::string>& known, const std::string& where) {
  for (const auto& [key, value] : object.items()) {
    if (known.count(key) == 0)
      return absl::InvalidArgumentError(absl::StrCat(where, ": unknown field '", key.substr(0, 60), "' (fields: ",
                                                     absl::StrJoin(known, ", "), ")"));
  }
  return absl::OkStatus();
}

absl::StatusOr<std::string> StringField(const json& object, const std::string& key, const std::string& where,
                                        bool required) {
  const auto it = object.find(key);
  if (it == object.end()) {
    if (required) return absl::InvalidArgumentError(absl::StrCat(where, ": missing field '", key, "'"));
    return std::string();
  }
  if (!it->is_string())
    return absl::InvalidArgumentError(absl::StrCat(where, ": field '", key, "' must be a string, not ", it->type_name()));
  return it->get<std::string>();
}

absl::StatusOr<ReviewedConcept> ParseConcept(const json& c, const std::string& where) {
  if (c.is_string()) return ReviewedConcept{c.get<std::string>(), "", "", ""};
  if (!c.is_object()) return absl::InvalidArgumentError(absl::StrCat(where, " must be an object or a name"));
  if (absl::Status s = Unknown(c, {"name", "type", "description", "exception"}, where); !s.ok()) return s;
  ReviewedConcept r;
  absl::StatusOr<std::string> name = StringField(c, "name", where, true);
  absl::StatusOr<std::string> description = StringField(c, "description", where, false);
  absl::StatusOr<std::string> exception = StringField(c, "exception", where, false);
  absl::StatusOr<std::string> type = StringField(c, "type", where, false);
  for (const auto* s : {&name, &description, &exception, &type})
    if (!s->ok()) return s->status();
  r.name = *name;
  r.description = *description;
  r.exception = *exception;
  return r;
}

}  // namespace

absl::StatusOr<ReviewFile> ParseReviewFile(const std::string& text, const std::string& source) {
  const json j = json::parse(text, nullptr, /*allow_exceptions=*/false);
  if (j.is_discarded()) return absl::InvalidArgumentError(absl::StrCat(source, ": not valid JSON"));
  if (!j.is_object()) return absl::InvalidArgumentError(absl::StrCat(source, ": must be a JSON object"));
  if (absl::Status s = Unknown(j, {"format", "task", "objects", "concepts", "dropped", "proposal"}, source); !s.ok())
    return s;
  const std::string format = j.value("format", std::string());
  if (format != kReviewFileFormat)
    return absl::InvalidArgumentError(
        absl::StrCat(source, ": field 'format' is '", format.substr(0, 60), "', expected '", kReviewFileFormat, "'"));
  ReviewFile f;
  absl::StatusOr<std::string> task = StringField(j, "task", source, true);
  if (!task.ok()) return task.status();
  f.task = *task;
  if (f.task.empty()) return absl::InvalidArgumentError(absl::StrCat(source, ": field 'task' is empty"));
  const json objects = j.value("objects", json::array());
  if (!objects.is_array()) return absl::InvalidArgumentError(absl::StrCat(source, ": field 'objects' must be an array"));
  for (size_t i = 0; i < objects.size(); ++i) {
    if (!objects[i].is_string())
      return absl::InvalidArgumentError(absl::StrCat(source, ": objects[", i, "] must be a string"));
    f.objects.push_back(objects[i].get<std::string>());
  }
  const auto concepts = j.find("concepts");
  if (concepts == j.end() || !concepts->is_array())
    return absl::InvalidArgumentError(absl::StrCat(source, ": field 'concepts' must be an array"));
  for (size_t i = 0; i < concepts->size(); ++i) {
    absl::StatusOr<ReviewedConcept> c = ParseConcept((*concepts)[i], absl::StrCat(source, ": concepts[", i, "]"));
    if (!c.ok()) return c.status();
    f.concepts.push_back(*std::move(c));
  }
  const json dropped = j.value("dropped", json::array());
  if (!dropped.is_array()) return absl::InvalidArgumentError(absl::StrCat(source, ": field 'dropped' must be an array"));
  for (const json& d : dropped) {
    if (d.is_object()) f.dropped.push_back({d.value("name", std::string()), d.value("reason", std::string())});
  }
  f.proposal = j.value("proposal", json::object());
  return f;
}

std::string FormatReviewFile(const ReviewFile& file) {
  json concepts = json::array();
  for (const ReviewedConcept& c : file.concepts) {
    json o = {{"name", c.name}};
    if (!c.type.empty()) o["type"] = c.type;
    o["description"] = c.description;
    if (!c.exception.empty()) o["exception"] = c.exception;
    concepts.push_back(o);
  }
  json dropped = json::array();
  for (const DroppedConcept& d : file.dropped) dropped.push_back({{"name", d.name}, {"reason", d.reason}});
  const json j = {{"format", kReviewFileFormat}, {"task", file.task},      {"objects", file.objects},
                  {"concepts", concepts},        {"dropped", dropped},     {"proposal", file.proposal}};
  return j.dump(2) + "\n";
}

absl::Status ValidateReviewFile(ReviewFile& file) {
  std::vector<std::string> problems;
  if (file.concepts.empty()) problems.push_back("the set has no concepts");
  if (file.concepts.size() > static_cast<size_t>(kMaxConcepts))
    problems.push_back(absl::StrCat("the set has ", file.concepts.size(), " concepts; at most ", kMaxConcepts));
  ObjectVocabulary objects;
  for (const std::string& o : file.objects) {
    if (!IsSnakeCaseName(o))
      problems.push_back(absl::StrCat("object '", o.substr(0, 60), "' is not a snake_case name"));
    objects.insert(o);
  }
  std::set<std::string> seen;
  for (ReviewedConcept& c : file.concepts) {
    if (!seen.insert(c.name).second) problems.push_back(absl::StrCat("'", c.name, "' is listed twice"));
    if (c.description.size() > kMaxDescriptionBytes)
      problems.push_back(absl::StrCat("'", c.name, "': the description has ", c.description.size(), " bytes; at most ",
                                      kMaxDescriptionBytes));
    absl::StatusOr<ConceptType> t = ClassifyConcept(c.name, objects);
    if (t.ok()) {
      c.type = std::string(ConceptTypeName(*t));
    } else if (!c.exception.empty() && IsSnakeCaseName(c.name)) {
      c.type = "exception";
    } else {
      problems.push_back(absl::StrCat(t.status().message(),
                                      "; rename it, add the object to 'objects', or keep it with an 'exception'"));
    }
  }
  if (problems.empty()) return absl::OkStatus();
  return absl::InvalidArgumentError(absl::StrCat(file.task, ": ", problems.size(), " problem(s):\n  ",
                                                 absl::StrJoin(problems, "\n  ")));
}

}  // namespace concepttree::concept_set
