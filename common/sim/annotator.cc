#include "common/sim/annotator.h"

#include <algorithm>
#include <random>

namespace concepttree::sim {
namespace {

bool Has(std::string_view name, std::string_view part) { return name.find(part) != std::string_view::npos; }

// A fresh generator per query, keyed by (seed, key, salt): labels do not depend on the
// order of the calls.
std::mt19937_64 Stream(uint64_t seed, uint64_t key, uint32_t salt) {
  std::seed_seq seq{static_cast<uint32_t>(seed), static_cast<uint32_t>(seed >> 32), static_cast<uint32_t>(key),
                    static_cast<uint32_t>(key >> 32), salt};
  return std::mt19937_64(seq);
}

}  // namespace

ConceptRates DefaultConceptRates(std::string_view n) {
  // Most specific first: a cup "contains_dark_liquid" is a darkness judgement.
  if (Has(n, "dark_liquid") || Has(n, "tilted") || Has(n, "pouring")) return {0.04, 0.22};
  if (Has(n, "powder")) return {0.04, 0.18};
  if (Has(n, "empty") || Has(n, "contains")) return {0.03, 0.10};
  if (Has(n, "above")) return {0.03, 0.08};
  if (Has(n, "inside")) return {0.02, 0.07};
  if (Has(n, "upright")) return {0.02, 0.06};
  if (Has(n, "door_open") || Has(n, "fridge_open")) return {0.01, 0.03};
  if (Has(n, "visible")) return {0.02, 0.04};
  return {0.02, 0.05};  // on_counter, on_surface, on_plate, ...
}

SimulatedVlmAnnotator::SimulatedVlmAnnotator(const TaskSpec& task, uint64_t seed, const AnnotatorOptions& options)
    : task_(&task), seed_(seed), options_(options) {
  for (const std::string& c : task.concepts) {
    ConceptRates r = DefaultConceptRates(c);
    r.fp = std::clamp(r.fp * options_.rate_scale, 0.0, 1.0);
    r.fn = std::clamp(r.fn * options_.rate_scale, 0.0, 1.0);
    rates_.push_back(r);
  }
}

double SimulatedVlmAnnotator::ProbabilityOne(int k, bool truth, float salience) const {
  const ConceptRates& r = rates_[static_cast<size_t>(k)];
  if (!truth) return r.fp;
  const double s = std::clamp(static_cast<double>(salience), 0.0, 1.0);
  const double miss = std::clamp(options_.uncertain_miss * options_.rate_scale, 0.0, 1.0) * (1.0 - s);
  return (1.0 - r.fn) * (1.0 - miss);
}

std::vector<uint8_t> SimulatedVlmAnnotator::Label(const ConceptTruth& truth, uint64_t query_key) const {
  std::mt19937_64 rng = Stream(seed_, query_key, 0x71u);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  std::vector<uint8_t> out(task_->concepts.size(), 0);
  for (size_t k = 0; k < out.size() && k < truth.value.size(); ++k) {
    const float s = k < truth.salience.size() ? truth.salience[k] : 1.f;
    out[k] = u(rng) < ProbabilityOne(static_cast<int>(k), truth.value[k] != 0, s) ? 1 : 0;
  }
  return out;
}

SimulatedSimilarityAnnotator::SimulatedSimilarityAnnotator(const TaskSpec& task, uint64_t seed, const SimilarityOptions& options)
    : seed_(seed), options_(options) {
  std::mt19937_64 rng = Stream(seed_, 0, 0xB1u);
  std::normal_distribution<float> n(0.f, options_.concept_bias);
  for (size_t k = 0; k < task.concepts.size(); ++k) bias_.push_back(n(rng));
}

std::vector<float> SimulatedSimilarityAnnotator::Score(const ConceptTruth& truth, uint64_t frame_key) const {
  std::mt19937_64 rng = Stream(seed_, frame_key, 0xC7u);
  std::normal_distribution<float> n(0.f, options_.noise);
  std::vector<float> out(bias_.size(), 0.f);
  for (size_t k = 0; k < out.size(); ++k) {
    const bool t = k < truth.value.size() && truth.value[k] != 0;
    const float s = k < truth.salience.size() ? truth.salience[k] : 1.f;
    out[k] = options_.base + bias_[k] + (t ? options_.signal * s : 0.f) + n(rng);
  }
  return out;
}

}  // namespace concepttree::sim
