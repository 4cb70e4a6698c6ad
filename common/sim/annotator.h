// Simulated annotators (they stand in for paid models; every output that uses them says
// "simulated"):
//  - SimulatedVlmAnnotator: the paper's VLM verifier (App. A.2/A.3). Ground truth -> 0/1
//    labels with per-concept false-positive / false-negative rates, higher for subtle
//    concepts (dark liquid, tilted, pouring, powder), plus the prompt's "if uncertain,
//    output 0" bias: a true concept that shows with low salience is missed more often.
//  - SimulatedSimilarityAnnotator: CLIP-style image/concept similarities, continuous and
//    only weakly tied to the truth (Label-free-CBM baseline, "w/ CLIP target" ablation).
//
//   SimulatedVlmAnnotator vlm(GetTask("coffee"), /*seed=*/7);
//   std::vector<uint8_t> y = vlm.Label(truth, /*query_key=*/window_first_frame);
//
// Model: P(label 1 | true, salience s) = (1 - fn) * (1 - uncertain_miss * (1 - s));
//        P(label 1 | false)            = fp.
// Labels are a deterministic function of (seed, query_key, truth): re-running an episode
// gives the same labels, in any order.
//
// Thread-safety: immutable after construction; const methods are safe concurrently.
#pragma once

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "common/sim/concepts.h"
#include "common/sim/task.h"

namespace concepttree::sim {

struct ConceptRates {
  double fp = 0.02;  // P(label 1 | concept false)
  double fn = 0.05;  // P(label 0 | concept true, clearly visible)
};

// The default rates for a concept, by what its name describes (docs/SIMULATOR.md).
ConceptRates DefaultConceptRates(std::string_view concept_name);

struct AnnotatorOptions {
  std::string id = "sim-vlm-v1";
  // Extra miss probability at salience 0 ("if uncertain, output 0").
  double uncertain_miss = 0.6;
  // Multiplies every fp / fn rate (0 gives a perfect annotator; for tests).
  double rate_scale = 1.0;
};

// The VLM of an episode with scene seed s is SimulatedVlmAnnotator(task, s ^ kVlmSeedSalt),
// queried with the frame key of the window's first frame (50 k for window k), wherever the
// episode is generated (sim::Kitchen, the simulated controller's labeler).
inline constexpr uint64_t kVlmSeedSalt = 0x766C6D0000000000ull;

class SimulatedVlmAnnotator {
 public:
  SimulatedVlmAnnotator(const TaskSpec& task, uint64_t seed, const AnnotatorOptions& options = {});

  const std::string& id() const { return options_.id; }
  uint64_t seed() const { return seed_; }
  double uncertain_miss() const { return options_.uncertain_miss; }
  const std::vector<ConceptRates>& rates() const { return rates_; }  // task concept order

  double ProbabilityOne(int concept_index, bool truth, float salience) const;
  // One VLM query on one image: a 0/1 label per concept.
  std::vector<uint8_t> Label(const ConceptTruth& truth, uint64_t query_key) const;

 private:
  const TaskSpec* task_;
  uint64_t seed_;
  AnnotatorOptions options_;
  std::vector<ConceptRates> rates_;
};

struct SimilarityOptions {
  std::string id = "sim-clip-v1";
  float base = 0.21f;     // typical CLIP cosine similarity of an image and a phrase
  float signal = 0.03f;   // added when the concept holds (times its salience)
  float noise = 0.02f;    // per-frame Gaussian noise
  float concept_bias = 0.015f;  // per-concept offset spread (some phrases score higher)
};

class SimulatedSimilarityAnnotator {
 public:
  SimulatedSimilarityAnnotator(const TaskSpec& task, uint64_t seed, const SimilarityOptions& options = {});

  const std::string& id() const { return options_.id; }
  uint64_t seed() const { return seed_; }
  const SimilarityOptions& options() const { return options_; }
  // One similarity per concept for one frame; deterministic in (seed, frame_key, truth).
  std::vector<float> Score(const ConceptTruth& truth, uint64_t frame_key) const;

 private:
  uint64_t seed_;
  SimilarityOptions options_;
  std::vector<float> bias_;
};

}  // namespace concepttree::sim
