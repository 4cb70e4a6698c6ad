#include "common/sim/episode_io.h"

#include <algorithm>

#include "absl/strings/str_cat.h"
#include "common/recording/json_fields.h"
#include "common/util/status_macros.h"

namespace concepttree::sim {
namespace {

namespace json = recording::json;
using json::Bad;
using json::Field;
using json::Integer;
using json::Number;
using json::Round4;
using json::String;
using Json = nlohmann::json;
using OJson = nlohmann::ordered_json;

OJson Point(cv::Point2f p) { return OJson::array({Round4(p.x), Round4(p.y)}); }

absl::StatusOr<cv::Point2f> PointFromJson(const Json& p, const std::string& source, const std::string& where) {
  if (!p.is_array() || p.size() != 2 || !p[0].is_number() || !p[1].is_number())
    return Bad(source, where, "expected [x, y]");
  return cv::Point2f(p[0].get<float>(), p[1].get<float>());
}

OJson VariationToJson(const Variation& v, const TaskSpec* task) {
  // Only the objects of this task's scene (all of them for an unknown task).
  std::vector<bool> present(kNumItemKinds, task == nullptr);
  if (task != nullptr)
    for (const ItemPose& it : SceneModel(task->task_id, v).RestPose(State::Initial(task->task_id)).items)
      present[static_cast<size_t>(it.kind)] = true;
  OJson j;
  j["lighting"] = {{"gain", Round4(v.lighting.gain)},
                   {"bias", Round4(v.lighting.bias)},
                   {"temperature", Round4(v.lighting.temperature)},
                   {"direction", Round4(v.lighting.direction)}};
  j["camera_shift"] = Point(v.camera_shift);
  j["camera_shake"] = Round4(v.camera_shake);
  j["noise_sigma"] = Round4(v.noise_sigma);
  j["blur_sigma"] = Round4(v.blur_sigma);
  OJson placement = OJson::object();
  for (size_t k = 0; k < v.placement.size() && k < static_cast<size_t>(kNumItemKinds); ++k) {
    const auto kind = static_cast<ItemKind>(k);
    if (kind == ItemKind::kDistractor || !present[k]) continue;
    placement[std::string(ItemName(kind))] = Point(v.placement[k]);
  }
  j["placement"] = placement;
  j["elongated_red_style"] = v.elongated_red_style;
  j["elongated_yellow_style"] = v.elongated_yellow_style;
  OJson ds = OJson::array();
  for (const Distractor& d : v.distractors)
    ds.push_back({{"category", std::string(DistractorName(d.category))},
                  {"colour", {d.colour[0], d.colour[1], d.colour[2]}},
                  {"base", Point(d.base)}});
  j["distractors"] = ds;
  return j;
}

absl::StatusOr<Distractor> DistractorFromJson(const Json& dj, const std::string& source, const std::string& where) {
  ASSIGN_OR_RETURN(std::string cat, String(dj, "category", source, where));
  Distractor d;
  bool found = false;
  for (int c = 0; c < kNumDistractorCategories; ++c)
    if (DistractorName(static_cast<DistractorCategory>(c)) == cat) d.category = static_cast<DistractorCategory>(c), found = true;
  if (!found) return Bad(source, where, absl::StrCat("unknown distractor category '", cat, "'"));
  ASSIGN_OR_RETURN(const Json* col, Field(dj, "colour", source, where));
  if (!col->is_array() || col->size() != 3 ||
      !std::all_of(col->begin(), col->end(), [](const Json& c) { return c.is_number_integer(); }))
    return Bad(source, where, "colour must be [r, g, b] integers");
  for (int c = 0; c < 3; ++c) d.colour[c] = static_cast<uint8_t>(std::clamp((*col)[c].get<int>(), 0, 255));
  ASSIGN_OR_RETURN(const Json* base, Field(dj, "base", source, where));
  ASSIGN_OR_RETURN(d.base, PointFromJson(*base, source, where + ".base"));
  return d;
}

absl::StatusOr<Variation> VariationFromJson(const Json& j, const std::string& source) {
  const std::string w = "variation";
  Variation v;
  v.placement.assign(kNumItemKinds, cv::Point2f(0, 0));
  ASSIGN_OR_RETURN(const Json* l, Field(j, "lighting", source, w));
  ASSIGN_OR_RETURN(double gain, Number(*l, "gain", source, w + ".lighting"));
  ASSIGN_OR_RETURN(double bias, Number(*l, "bias", source, w + ".lighting"));
  ASSIGN_OR_RETURN(double temp, Number(*l, "temperature", source, w + ".lighting"));
  ASSIGN_OR_RETURN(double dir, Number(*l, "direction", source, w + ".lighting"));
  v.lighting = {static_cast<float>(gain), static_cast<float>(bias), static_cast<float>(temp), static_cast<float>(dir)};
  ASSIGN_OR_RETURN(const Json* shift, Field(j, "camera_shift", source, w));
  ASSIGN_OR_RETURN(v.camera_shift, PointFromJson(*shift, source, w + ".camera_shift"));
  ASSIGN_OR_RETURN(double shake, Number(j, "camera_shake", source, w));
  ASSIGN_OR_RETURN(double noise, Number(j, "noise_sigma", source, w));
  ASSIGN_OR_RETURN(double blur, Number(j, "blur_sigma", source, w));
  v.camera_shake = static_cast<float>(shake);
  v.noise_sigma = static_cast<float>(noise);
  v.blur_sigma = static_cast<float>(blur);
  ASSIGN_OR_RETURN(const Json* placement, Field(j, "placement", source, w));
  if (!placement->is_object()) return Bad(source, w + ".placement", "expected an object");
  for (auto it = placement->begin(); it != placement->end(); ++it) {
    int kind = -1;
    for (int k = 0; k < kNumItemKinds; ++k)
      if (ItemName(static_cast<ItemKind>(k)) == it.key()) kind = k;
    if (kind < 0) return Bad(source, w + ".placement", absl::StrCat("unknown object '", it.key(), "'"));
    ASSIGN_OR_RETURN(v.placement[kind], PointFromJson(it.value(), source, w + ".placement." + it.key()));
  }
  ASSIGN_OR_RETURN(int64_t red, Integer(j, "elongated_red_style", source, w));
  ASSIGN_OR_RETURN(int64_t yellow, Integer(j, "elongated_yellow_style", source, w));
  v.elongated_red_style = static_cast<int>(red);
  v.elongated_yellow_style = static_cast<int>(yellow);
  ASSIGN_OR_RETURN(const Json* ds, Field(j, "distractors", source, w));
  if (!ds->is_array()) return Bad(source, w + ".distractors", "expected an array");
  for (size_t i = 0; i < ds->size(); ++i) {
    ASSIGN_OR_RETURN(Distractor d, DistractorFromJson((*ds)[i], source, absl::StrCat(w, ".distractors[", i, "]")));
    v.distractors.push_back(d);
  }
  return v;
}

OJson SimilarityToJson(const SimilarityInfo& s) {
  return {{"id", s.id},
          {"simulated", true},
          {"seed", s.seed},
          {"base", Round4(s.options.base)},
          {"signal", Round4(s.options.signal)},
          {"noise", Round4(s.options.noise)},
          {"concept_bias", Round4(s.options.concept_bias)}};
}

absl::StatusOr<SimilarityInfo> SimilarityFromJson(const Json& s, const std::string& source) {
  SimilarityInfo info;
  ASSIGN_OR_RETURN(info.id, String(s, "id", source, "similarity_annotator"));
  if (auto k = s.find("seed"); k != s.end() && k->is_number_integer()) info.seed = k->get<uint64_t>();
  if (auto k = s.find("base"); k != s.end() && k->is_number()) info.options.base = k->get<float>();
  if (auto k = s.find("signal"); k != s.end() && k->is_number()) info.options.signal = k->get<float>();
  if (auto k = s.find("noise"); k != s.end() && k->is_number()) info.options.noise = k->get<float>();
  if (auto k = s.find("concept_bias"); k != s.end() && k->is_number()) info.options.concept_bias = k->get<float>();
  info.options.id = info.id;
  return info;
}

recording::AnnotatorRecord AnnotatorToRecord(const AnnotatorInfo& a) {
  recording::AnnotatorRecord r;
  r.id = a.id;
  r.kind = a.kind;
  r.seed = a.seed;
  r.uncertain_miss = a.uncertain_miss;
  r.labelled_frames = a.labelled_frames;
  for (const ConceptRates& c : a.rates) r.rates.push_back({c.fp, c.fn});
  if (a.kind == "simulated") r.model = "P(1|true,salience s) = (1-fn)*(1-uncertain_miss*(1-s)); P(1|false) = fp";
  return r;
}

AnnotatorInfo AnnotatorFromRecord(const recording::AnnotatorRecord& r) {
  AnnotatorInfo a;
  a.id = r.id;
  a.kind = r.kind;
  a.seed = r.seed;
  a.uncertain_miss = r.uncertain_miss;
  a.labelled_frames = r.labelled_frames;
  for (const auto& c : r.rates) a.rates.push_back({c.fp, c.fn});
  return a;
}

}  // namespace

recording::Recording ToRecording(const Episode& ep) {
  recording::Recording rec;
  rec.task = ep.task;
  rec.split = std::string(SplitName(ep.split));
  rec.seed = ep.seed;
  rec.frame_rate_hz = kFrameRateHz;
  rec.window_frames = kWindowFrames;
  rec.concepts = ep.concepts;
  rec.storage = ep.storage;
  rec.frame_width = ep.frame_width;
  rec.frame_height = ep.frame_height;
  rec.source_width = kFrameWidth;
  rec.source_height = kFrameHeight;
  rec.crop = ep.crop;
  rec.provenance = ep.provenance;
  if (ep.annotator) rec.annotator = AnnotatorToRecord(*ep.annotator);
  if (ep.variation) {
    auto spec = FindTask(ep.task);
    rec.simulator["variation"] = VariationToJson(*ep.variation, spec.ok() ? *spec : nullptr);
  }
  if (ep.similarity) rec.simulator["similarity_annotator"] = SimilarityToJson(*ep.similarity);
  rec.final_state = ep.final_state;
  rec.goal_reached = ep.goal_reached;
  for (const SkillWindow& w : ep.windows) {
    recording::RecordedWindow& r = rec.windows.emplace_back();
    r.step = w.step;
    r.skill = w.skill;
    r.first_frame = w.first_frame;
    r.num_frames = w.num_frames();
    r.images = w.frames;
    r.labels = w.labels;
    for (const ConceptTruth& t : w.truth) {
      r.truth.push_back(t.value);
      r.salience.push_back(t.salience);
    }
    r.similarity = w.similarity;
  }
  return rec;
}

absl::StatusOr<Episode> FromRecording(recording::Recording rec, const std::string& source) {
  Episode ep;
  ASSIGN_OR_RETURN(const TaskSpec* spec, FindTask(rec.task));
  ep.task = spec->id;
  ASSIGN_OR_RETURN(ep.split, ParseSplit(rec.split));
  ep.seed = rec.seed;
  ep.concepts = std::move(rec.concepts);
  ep.storage = rec.storage;
  ep.crop = rec.crop;
  ep.frame_width = rec.frame_width;
  ep.frame_height = rec.frame_height;
  ep.provenance = std::move(rec.provenance);
  if (rec.annotator) ep.annotator = AnnotatorFromRecord(*rec.annotator);
  if (rec.simulator.contains("variation")) {
    ASSIGN_OR_RETURN(Variation var, VariationFromJson(rec.simulator["variation"], source));
    var.split = ep.split;
    var.seed = ep.seed;
    ep.variation = var;
  }
  if (rec.simulator.contains("similarity_annotator")) {
    ASSIGN_OR_RETURN(ep.similarity, SimilarityFromJson(rec.simulator["similarity_annotator"], source));
  }
  ep.final_state = std::move(rec.final_state);
  ep.goal_reached = rec.goal_reached;
  for (recording::RecordedWindow& r : rec.windows) {
    SkillWindow& w = ep.windows.emplace_back();
    w.step = r.step;
    w.skill = std::move(r.skill);
    w.first_frame = r.first_frame;
    w.length = r.num_frames;
    w.frames = std::move(r.images);
    w.labels = std::move(r.labels);
    for (size_t f = 0; f < r.truth.size(); ++f) w.truth.push_back({std::move(r.truth[f]), std::move(r.salience[f])});
    w.similarity = std::move(r.similarity);
  }
  return ep;
}

recording::VocabularyLookup CatalogueVocabulary() {
  return [](const std::string& task) -> absl::StatusOr<recording::TaskVocabulary> {
    absl::StatusOr<const TaskSpec*> spec = FindTask(task);
    if (!spec.ok()) return absl::InvalidArgumentError(spec.status().message());
    return recording::TaskVocabulary{.concepts = (*spec)->concepts, .skills = (*spec)->skills};
  };
}

absl::Status WriteEpisodeDir(const Episode& ep, const std::string& dir, const EpisodeWriteOptions& options) {
  return recording::WriteEpisodeDir(ToRecording(ep), dir, options);
}

absl::StatusOr<Episode> ReadEpisodeDir(const std::string& dir, const EpisodeReadOptions& options) {
  ASSIGN_OR_RETURN(recording::Recording rec,
                   recording::ReadEpisodeDir(dir, {.load_frames = options.load_frames, .vocabulary = CatalogueVocabulary()}));
  return FromRecording(std::move(rec), dir + "/episode.json");
}

OJson EpisodeToJson(const Episode& ep, const std::string& extension) {
  return recording::RecordingToJson(ToRecording(ep), extension);
}

absl::StatusOr<Episode> EpisodeFromJson(const Json& j, const std::string& source) {
  ASSIGN_OR_RETURN(recording::Recording rec, recording::RecordingFromJson(j, source, CatalogueVocabulary()));
  return FromRecording(std::move(rec), source);
}

}  // namespace concepttree::sim
