// The concept naming grammar of the paper (App. A.1): every concept is a binary, visually
// observable predicate whose name has one of eight shapes, with objects drawn from the task's
// skill library (or objects a reviewer adds). This is what `ctree concepts propose` filters an
// LLM's candidates with and what `ctree concepts validate` checks a reviewed file against.
//
//   type                  shapes (obj, a, b: objects; place: surface, counter or an object)
//   visibility            obj_visible
//   spatial_relation      obj_on_surface, obj_on_counter, obj_on_<place>, a_inside_b, a_above_b
//   container_state       obj_empty, obj_contains_liquid, obj_contains_dark_liquid
//   object_state          obj_upright, obj_tilted
//   interaction_proxy     a_pouring_to_b
//   appliance_state       obj_door_open
//   generic_group         any_object_on_<place>, any_object_inside_b, object_on_<place>,
//                         object_inside_b
//   shape_appearance      round[_<colour>]_object_<rel>, elongated[_<colour>]_object_<rel>,
//                         small[_<colour>]_box_<rel>, box_object_<rel>
//                         (rel: on_<place> or inside_b; colours: kColours)
//
// Names are lower-case ASCII words joined by single underscores. An object may itself hold
// underscores (milk_bottle, gooseneck_kettle): every split is tried.
//
//   ObjectVocabulary v = ObjectsOfSkills({"open(fridge)", "move(milk_bottle, fridge)"});
//   absl::StatusOr<ConceptType> t = ClassifyConcept("milk_bottle_inside_fridge", v);
//
// Thread-safety: pure functions.
#pragma once

#include <set>
#include <string>
#include <string_view>
#include <vector>

#include "absl/status/statusor.h"

namespace concepttree::concept_set {

enum class ConceptType {
  kVisibility,
  kSpatialRelation,
  kContainerState,
  kObjectState,
  kInteractionProxy,
  kApplianceState,
  kGenericGroup,
  kShapeAppearance,
};

// "visibility", "spatial_relation", ... (the file format's spelling).
std::string_view ConceptTypeName(ConceptType t);

// Colours a shape/appearance concept may name.
inline constexpr std::string_view kColours[] = {"red",   "orange", "yellow", "green", "blue",  "purple", "pink",
                                                "brown", "black",  "white",  "grey",  "light", "dark"};

using ObjectVocabulary = std::set<std::string>;

// The objects a skill library names: every argument of every skill, "verb(a, b)". A name that
// is not of that form is an InvalidArgument naming it.
absl::StatusOr<ObjectVocabulary> ObjectsOfSkills(const std::vector<std::string>& skill_names);

// Lower-case ASCII letters and digits, words joined by single underscores.
bool IsSnakeCaseName(std::string_view name);

// A name's type, or InvalidArgument saying why it is none: not snake_case, no shape of the
// grammar, or a shape whose object is not in `objects` (naming the object and the vocabulary).
absl::StatusOr<ConceptType> ClassifyConcept(std::string_view name, const ObjectVocabulary& objects);

}  // namespace concepttree::concept_set
