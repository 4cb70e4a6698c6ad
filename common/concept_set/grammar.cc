#include "common/concept_set/grammar.h"

#include <algorithm>
#include <functional>

#include "absl/strings/ascii.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "absl/strings/str_split.h"
#include "absl/strings/strip.h"

namespace concepttree::concept_set {
namespace {

// One element of a name's shape.
struct Slot {
  enum Kind { kWord, kObject, kPlace, kOptionalColour } kind;
  std::string_view word = {};  // kWord
};
Slot W(std::string_view w) { return {Slot::kWord, w}; }
constexpr Slot kObj{Slot::kObject};
constexpr Slot kPlace{Slot::kPlace};
constexpr Slot kColour{Slot::kOptionalColour};

struct Shape {
  ConceptType type;
  std::vector<Slot> slots;
};

// Reserved words open the generic and shape concepts, so they are tried first.
const std::vector<Shape>& Shapes() {
  static const std::vector<Shape>* shapes = [] {
    auto* s = new std::vector<Shape>;
    using T = ConceptType;
    s->push_back({T::kGenericGroup, {W("any"), W("object"), W("on"), kPlace}});
    s->push_back({T::kGenericGroup, {W("any"), W("object"), W("inside"), kObj}});
    s->push_back({T::kGenericGroup, {W("object"), W("on"), kPlace}});
    s->push_back({T::kGenericGroup, {W("object"), W("inside"), kObj}});
    const std::vector<std::vector<Slot>> figures = {
        {W("round"), kColour, W("object")}, {W("elongated"), kColour, W("object")},
        {W("small"), kColour, W("box")}, {W("box"), W("object")}};
    const std::vector<std::vector<Slot>> relations = {{W("on"), kPlace}, {W("inside"), kObj}};
    for (const auto& f : figures) {
      for (const auto& r : relations) {
        std::vector<Slot> slots = f;
        slots.insert(slots.end(), r.begin(), r.end());
        s->push_back({T::kShapeAppearance, slots});
      }
    }
    s->push_back({T::kVisibility, {kObj, W("visible")}});
    s->push_back({T::kApplianceState, {kObj, W("door"), W("open")}});
    s->push_back({T::kContainerState, {kObj, W("empty")}});
    s->push_back({T::kContainerState, {kObj, W("contains"), W("liquid")}});
    s->push_back({T::kContainerState, {kObj, W("contains"), W("dark"), W("liquid")}});
    s->push_back({T::kObjectState, {kObj, W("upright")}});
    s->push_back({T::kObjectState, {kObj, W("tilted")}});
    s->push_back({T::kInteractionProxy, {kObj, W("pouring"), W("to"), kObj}});
    s->push_back({T::kSpatialRelation, {kObj, W("on"), kPlace}});
    s->push_back({T::kSpatialRelation, {kObj, W("inside"), kObj}});
    s->push_back({T::kSpatialRelation, {kObj, W("above"), kObj}});
    return s;
  }();
  return *shapes;
}

bool IsColour(std::string_view w) { return std::find(std::begin(kColours), std::end(kColours), w) != std::end(kColours); }

// Matches words[i..] against slots[k..]. With `objects` null every run of words is an object;
// the objects a match used are appended to `used`.
bool Match(const std::vector<std::string>& words, size_t i, const std::vector<Slot>& slots, size_t k,
           const ObjectVocabulary* objects, std::vector<std::string>& used) {
  if (k == slots.size()) return i == words.size();
  const Slot& s = slots[k];
  switch (s.kind) {
    case Slot::kWord:
      return i < words.size() && words[i] == s.word && Match(words, i + 1, slots, k + 1, objects, used);
    case Slot::kOptionalColour:
      if (i < words.size() && IsColour(words[i]) && Match(words, i + 1, slots, k + 1, objects, used)) return true;
      return Match(words, i, slots, k + 1, objects, used);
    case Slot::kPlace:
      if (i + 1 == words.size() && (words[i] == "surface" || words[i] == "counter") &&
          Match(words, i + 1, slots, k + 1, objects, used))
        return true;
      [[fallthrough]];
    case Slot::kObject:
      for (size_t j = i + 1; j <= words.size(); ++j) {
        std::string object = absl::StrJoin(words.begin() + static_cast<ptrdiff_t>(i),
                                           words.begin() + static_cast<ptrdiff_t>(j), "_");
        if (objects != nullptr && objects->count(object) == 0) continue;
        used.push_back(object);
        if (Match(words, j, slots, k + 1, objects, used)) return true;
        used.pop_back();
      }
      return false;
  }
  return false;
}

}  // namespace

std::string_view ConceptTypeName(ConceptType t) {
  switch (t) {
    case ConceptType::kVisibility: return "visibility";
    case ConceptType::kSpatialRelation: return "spatial_relation";
    case ConceptType::kContainerState: return "container_state";
    case ConceptType::kObjectState: return "object_state";
    case ConceptType::kInteractionProxy: return "interaction_proxy";
    case ConceptType::kApplianceState: return "appliance_state";
    case ConceptType::kGenericGroup: return "generic_group";
    case ConceptType::kShapeAppearance: return "shape_appearance";
  }
  return "unknown";
}

bool IsSnakeCaseName(std::string_view name) {
  if (name.empty() || name.front() == '_' || name.back() == '_') return false;
  char prev = 0;
  for (char c : name) {
    const bool ok = (c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') || c == '_';
    if (!ok || (c == '_' && prev == '_')) return false;
    prev = c;
  }
  return true;
}

absl::StatusOr<ObjectVocabulary> ObjectsOfSkills(const std::vector<std::string>& skill_names) {
  ObjectVocabulary objects;
  for (const std::string& skill : skill_names) {
    const size_t open = skill.find('(');
    if (open == std::string::npos || open == 0 || skill.back() != ')')
      return absl::InvalidArgumentError(absl::StrCat("skill '", skill, "' is not of the form verb(object, ...)"));
    const std::string args = skill.substr(open + 1, skill.size() - open - 2);
    for (absl::string_view a : absl::StrSplit(args, ',')) {
      const std::string object(absl::StripAsciiWhitespace(a));
      if (!IsSnakeCaseName(object))
        return absl::InvalidArgumentError(
            absl::StrCat("skill '", skill, "' has an argument '", object, "' that is not a snake_case object name"));
      objects.insert(object);
    }
  }
  return objects;
}

absl::StatusOr<ConceptType> ClassifyConcept(std::string_view name_view, const ObjectVocabulary& objects) {
  const std::string name(name_view);
  if (!IsSnakeCaseName(name))
    return absl::InvalidArgumentError(absl::StrCat(
        "'", name, "' is not snake_case (lower-case letters and digits, words joined by single underscores)"));
  const std::vector<std::string> words = absl::StrSplit(name, '_');
  for (const Shape& s : Shapes()) {
    std::vector<std::string> used;
    if (Match(words, 0, s.slots, 0, &objects, used)) return s.type;
  }
  // No shape with known objects: is it a shape at all, and which object is unknown?
  for (const Shape& s : Shapes()) {
    std::vector<std::string> used;
    if (!Match(words, 0, s.slots, 0, nullptr, used)) continue;
    std::vector<std::string> unknown;
    for (const std::string& o : used) {
      if (objects.count(o) == 0) unknown.push_back("'" + o + "'");
    }
    return absl::InvalidArgumentError(absl::StrCat(
        "'", name, "' has the shape of a ", std::string(ConceptTypeName(s.type)), " concept but ", absl::StrJoin(unknown, ", "),
        unknown.size() == 1 ? " is not an object" : " are not objects", " of the task (objects: ",
        absl::StrJoin(objects, ", "), ")"));
  }
  return absl::InvalidArgumentError(absl::StrCat(
      "'", name,
      "' fits none of the grammar's concept types (visibility, spatial relation, container state, object state, "
      "interaction proxy, appliance state, generic group, shape/appearance)"));
}

}  // namespace concepttree::concept_set
