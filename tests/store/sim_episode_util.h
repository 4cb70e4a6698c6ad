// A small simulated episode written with the simulator's own writer, and the task records a
// store needs before it imports one (its concept set and skill library), for import tests.
#pragma once

#include <filesystem>

#include "common/sim/episode.h"
#include "common/sim/episode_io.h"
#include "common/sim/task.h"
#include "common/sim/task_proto.h"
#include "concepttree/v1/common.pb.h"
#include "gtest/gtest.h"

namespace concepttree::store::testing {

inline constexpr int kSide = 16;       // stored frame size
inline constexpr int kPerWindow = 3;   // frames per skill window

// A fruits-snacks episode of the expert sequence's first two skills, three 16x16 frames each:
// frame i is a flat colour, labels are frame 0's per window, truth changes per frame.
inline sim::Episode SmallEpisode() {
  const sim::TaskSpec& spec = sim::GetTask("fruits-snacks");
  sim::Episode ep;
  ep.task = spec.id;
  ep.split = sim::Split::kTrain;
  ep.seed = 42;
  ep.concepts = spec.concepts;
  ep.storage = sim::FrameStorage::kCropped;
  ep.crop = {280, 0, 720};
  ep.frame_width = ep.frame_height = kSide;
  sim::AnnotatorInfo a;
  a.id = "sim-vlm-v1";
  ep.annotator = a;
  ep.provenance.note = "store test";
  const size_t m = spec.concepts.size();
  for (int w = 0; w < 2; ++w) {
    sim::SkillWindow win;
    win.step = w;
    win.skill = spec.expert_sequence[w];
    win.first_frame = w * kPerWindow;
    win.length = kPerWindow;
    std::vector<uint8_t> first_labels(m, 0);
    first_labels[0] = static_cast<uint8_t>(w);  // concept 0 labelled 1 in the second window
    for (int f = 0; f < kPerWindow; ++f) {
      const int i = win.first_frame + f;
      win.frames.emplace_back(kSide, kSide, CV_8UC3, cv::Scalar(10 * i, 255 - 10 * i, 77));
      win.labels.push_back(first_labels);
      sim::ConceptTruth t;
      t.value.assign(m, 0);
      t.value[1] = static_cast<uint8_t>(i >= 2);
      t.salience.assign(m, 1.f);
      win.truth.push_back(t);
    }
    ep.windows.push_back(std::move(win));
  }
  return ep;
}

inline void WriteSmallEpisode(const std::filesystem::path& dir) {
  absl::Status s = sim::WriteEpisodeDir(SmallEpisode(), dir.string());
  ASSERT_TRUE(s.ok()) << s;
}

// The catalogue task's concept set (frozen, as `ctree store init-task` stores it) and its
// skill library: what a store must hold before it imports an episode of the task.
inline v1::ConceptSet TaskConceptSet(const std::string& task) {
  v1::ConceptSet set;
  set.set_task(task);
  set.set_frozen(true);
  for (const std::string& c : sim::GetTask(task).concepts) set.add_concepts()->set_name(c);
  return set;
}
inline v1::SkillLibrary TaskSkillLibrary(const std::string& task) { return sim::SkillLibraryProto(sim::GetTask(task)); }

}  // namespace concepttree::store::testing
