// Concept ground truth: each concept of the task's set judged on one frame's scene
// geometry, the way the paper's VLM prompt asks ("based ONLY on what is clearly visible").
//
//   SceneModel model(TaskId::kCola, variation);
//   ConceptTruth t = EvaluateConcepts(model.layout(), model.RestPose(state));
//   bool open = t.value[GetTask(TaskId::kCola).ConceptIndex("fridge_open")];
//
// Visibility rules: a closed (or less than half open) fridge or cabinet hides what is
// inside; the microwave's glass window shows its content, dimly; an object more than
// half covered by the arm is not visible. `salience` says how clearly a true concept
// shows (1 clear; lower for content seen through the microwave window, a thin liquid
// layer, powder inside the funnel, partial occlusion); the simulated annotator misses
// low-salience concepts more often ("if uncertain, output 0"). Exact rules per concept:
// docs/SIMULATOR.md.
//
// Thread-safety: pure functions.
#pragma once

#include <cstdint>
#include <vector>

#include "common/sim/scene.h"

namespace concepttree::sim {

struct ConceptTruth {
  std::vector<uint8_t> value;   // 0/1 per concept, in the task's concept order
  std::vector<float> salience;  // (0, 1] per concept; 1 for false concepts
  friend bool operator==(const ConceptTruth&, const ConceptTruth&) = default;
};

ConceptTruth EvaluateConcepts(const SceneLayout& layout, const ScenePose& pose);

// Below this openness a door hides the contents of its appliance.
inline constexpr float kDoorShowsInside = 0.55f;
// Above this arm coverage an object counts as not visible.
inline constexpr float kOccludedFraction = 0.5f;

}  // namespace concepttree::sim
