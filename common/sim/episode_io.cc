#include "common/sim/episode_io.h"

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "common/util/csv.h"
#include "common/util/status_macros.h"

namespace concepttree::sim {
namespace {

namespace fs = std::filesystem;
using Json = nlohmann::json;
using OJson = nlohmann::ordered_json;

absl::Status Bad(const std::string& source, const std::string& where, const std::string& what) {
  return absl::InvalidArgumentError(absl::StrCat(source, ": ", where.empty() ? "" : where + ": ", what));
}

std::string Round(double v) {
  char buf[32];
  std::snprintf(buf, sizeof(buf), "%.4g", v);
  return buf;
}
// Floats stored with 4 significant digits (the metadata stays small and diffable).
double R4(double v) { return std::stod(Round(v)); }

absl::StatusOr<const Json*> Field(const Json& obj, const char* key, const std::string& source, const std::string& where,
                                  bool required = true) {
  if (!obj.is_object()) return Bad(source, where, "expected a JSON object");
  auto it = obj.find(key);
  if (it == obj.end() || it->is_null()) {
    if (!required) return static_cast<const Json*>(nullptr);
    return Bad(source, where, absl::StrCat("missing field '", key, "'"));
  }
  return &*it;
}

absl::StatusOr<std::string> String(const Json& obj, const char* key, const std::string& source, const std::string& where) {
  ASSIGN_OR_RETURN(const Json* v, Field(obj, key, source, where));
  if (!v->is_string()) return Bad(source, where, absl::StrCat("field '", key, "' must be a string"));
  return v->get<std::string>();
}

absl::StatusOr<int64_t> Integer(const Json& obj, const char* key, const std::string& source, const std::string& where) {
  ASSIGN_OR_RETURN(const Json* v, Field(obj, key, source, where));
  if (!v->is_number_integer()) return Bad(source, where, absl::StrCat("field '", key, "' must be an integer"));
  return v->get<int64_t>();
}

absl::StatusOr<double> Number(const Json& obj, const char* key, const std::string& source, const std::string& where) {
  ASSIGN_OR_RETURN(const Json* v, Field(obj, key, source, where));
  if (!v->is_number()) return Bad(source, where, absl::StrCat("field '", key, "' must be a number"));
  return v->get<double>();
}

OJson Point(cv::Point2f p) { return OJson::array({R4(p.x), R4(p.y)}); }

OJson VariationToJson(const Variation& v, const TaskSpec* task) {
  // Only the objects of this task's scene (all of them for an unknown task).
  std::vector<bool> present(kNumItemKinds, task == nullptr);
  if (task != nullptr)
    for (const ItemPose& it : SceneModel(task->task_id, v).RestPose(State::Initial(task->task_id)).items)
      present[static_cast<size_t>(it.kind)] = true;
  OJson j;
  j["lighting"] = {{"gain", R4(v.lighting.gain)},
                   {"bias", R4(v.lighting.bias)},
                   {"temperature", R4(v.lighting.temperature)},
                   {"direction", R4(v.lighting.direction)}};
  j["camera_shift"] = Point(v.camera_shift);
  j["camera_shake"] = R4(v.camera_shake);
  j["noise_sigma"] = R4(v.noise_sigma);
  j["blur_sigma"] = R4(v.blur_sigma);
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

absl::StatusOr<Variation> VariationFromJson(const Json& j, const std::string& source) {
  const std::string w = "variation";
  Variation v;
  v.placement.assign(kNumItemKinds, cv::Point2f(0, 0));
  auto point = [&](const Json& p, const std::string& where) -> absl::StatusOr<cv::Point2f> {
    if (!p.is_array() || p.size() != 2 || !p[0].is_number() || !p[1].is_number())
      return Bad(source, where, "expected [x, y]");
    return cv::Point2f(p[0].get<float>(), p[1].get<float>());
  };
  ASSIGN_OR_RETURN(const Json* l, Field(j, "lighting", source, w));
  ASSIGN_OR_RETURN(double gain, Number(*l, "gain", source, w + ".lighting"));
  ASSIGN_OR_RETURN(double bias, Number(*l, "bias", source, w + ".lighting"));
  ASSIGN_OR_RETURN(double temp, Number(*l, "temperature", source, w + ".lighting"));
  ASSIGN_OR_RETURN(double dir, Number(*l, "direction", source, w + ".lighting"));
  v.lighting = {static_cast<float>(gain), static_cast<float>(bias), static_cast<float>(temp), static_cast<float>(dir)};
  ASSIGN_OR_RETURN(const Json* shift, Field(j, "camera_shift", source, w));
  ASSIGN_OR_RETURN(v.camera_shift, point(*shift, w + ".camera_shift"));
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
    ASSIGN_OR_RETURN(v.placement[kind], point(it.value(), w + ".placement." + it.key()));
  }
  ASSIGN_OR_RETURN(int64_t red, Integer(j, "elongated_red_style", source, w));
  ASSIGN_OR_RETURN(int64_t yellow, Integer(j, "elongated_yellow_style", source, w));
  v.elongated_red_style = static_cast<int>(red);
  v.elongated_yellow_style = static_cast<int>(yellow);
  ASSIGN_OR_RETURN(const Json* ds, Field(j, "distractors", source, w));
  if (!ds->is_array()) return Bad(source, w + ".distractors", "expected an array");
  for (size_t i = 0; i < ds->size(); ++i) {
    const std::string where = absl::StrCat(w, ".distractors[", i, "]");
    const Json& dj = (*ds)[i];
    ASSIGN_OR_RETURN(std::string cat, String(dj, "category", source, where));
    Distractor d;
    bool found = false;
    for (int c = 0; c < kNumDistractorCategories; ++c)
      if (DistractorName(static_cast<DistractorCategory>(c)) == cat) d.category = static_cast<DistractorCategory>(c), found = true;
    if (!found) return Bad(source, where, absl::StrCat("unknown distractor category '", cat, "'"));
    ASSIGN_OR_RETURN(const Json* col, Field(dj, "colour", source, where));
    if (!col->is_array() || col->size() != 3) return Bad(source, where, "colour must be [r, g, b]");
    for (int c = 0; c < 3; ++c) d.colour[c] = static_cast<uint8_t>(std::clamp((*col)[c].get<int>(), 0, 255));
    ASSIGN_OR_RETURN(const Json* base, Field(dj, "base", source, where));
    ASSIGN_OR_RETURN(d.base, point(*base, where + ".base"));
    v.distractors.push_back(d);
  }
  return v;
}

template <typename T>
absl::StatusOr<std::vector<T>> Vector(const Json& frame, const char* key, size_t n, const std::string& source,
                                      const std::string& where, bool binary) {
  ASSIGN_OR_RETURN(const Json* v, Field(frame, key, source, where));
  if (!v->is_array()) return Bad(source, where, absl::StrCat("'", key, "' must be an array"));
  if (v->size() != n)
    return Bad(source, where, absl::StrCat("'", key, "' has ", v->size(), " values, the concept set has ", n));
  std::vector<T> out;
  out.reserve(n);
  for (size_t k = 0; k < n; ++k) {
    const Json& x = (*v)[k];
    if (binary) {
      if (!x.is_number_integer() || (x.get<int>() != 0 && x.get<int>() != 1))
        return Bad(source, where, absl::StrCat("'", key, "'[", k, "] must be 0 or 1, got ", x.dump()));
      out.push_back(static_cast<T>(x.get<int>()));
    } else {
      if (!x.is_number() || !std::isfinite(x.get<double>()))
        return Bad(source, where, absl::StrCat("'", key, "'[", k, "] must be a finite number, got ", x.dump()));
      out.push_back(static_cast<T>(x.get<double>()));
    }
  }
  return out;
}

}  // namespace

std::string FrameFileName(int index, const std::string& extension) {
  char buf[48];
  std::snprintf(buf, sizeof(buf), "frames/%06d.%s", index, extension.c_str());
  return buf;
}

// Long by design: writes the manifest's fields in file order, the mirror of EpisodeFromJson.
OJson EpisodeToJson(const Episode& ep, const std::string& extension) {
  OJson j;
  j["format"] = kEpisodeFormat;
  j["version"] = kEpisodeFormatVersion;
  j["task"] = ep.task;
  j["split"] = std::string(SplitName(ep.split));
  j["seed"] = ep.seed;
  j["frame_rate_hz"] = kFrameRateHz;
  j["window_frames"] = kWindowFrames;
  j["num_frames"] = ep.num_frames();
  j["concepts"] = ep.concepts;
  OJson img;
  img["storage"] = std::string(FrameStorageName(ep.storage));
  img["format"] = ep.storage == FrameStorage::kNone ? "none" : extension;
  img["width"] = ep.frame_width;
  img["height"] = ep.frame_height;
  img["source_width"] = kFrameWidth;
  img["source_height"] = kFrameHeight;
  img["crop"] = {{"x", ep.crop.x}, {"y", ep.crop.y}, {"side", ep.crop.side}};
  img["resize"] = "opencv INTER_AREA";
  img["channel_order"] = "RGB";
  j["image"] = img;
  OJson prov;
  prov["source"] = ep.provenance.source;
  prov["generator"] = ep.provenance.generator;
  prov["generator_version"] = ep.provenance.generator_version;
  if (!ep.provenance.note.empty()) prov["note"] = ep.provenance.note;
  j["provenance"] = prov;
  if (ep.variation) {
    auto spec = FindTask(ep.task);
    j["variation"] = VariationToJson(*ep.variation, spec.ok() ? *spec : nullptr);
  }
  if (ep.annotator) {
    OJson a;
    a["id"] = ep.annotator->id;
    a["kind"] = ep.annotator->kind;
    if (ep.annotator->kind == "simulated") a["simulated"] = true;
    a["seed"] = ep.annotator->seed;
    a["labelled_frames"] = ep.annotator->labelled_frames;
    a["uncertain_miss"] = R4(ep.annotator->uncertain_miss);
    a["model"] = "P(1|true,salience s) = (1-fn)*(1-uncertain_miss*(1-s)); P(1|false) = fp";
    OJson rates = OJson::object();
    for (size_t k = 0; k < ep.annotator->rates.size() && k < ep.concepts.size(); ++k)
      rates[ep.concepts[k]] = {{"fp", R4(ep.annotator->rates[k].fp)}, {"fn", R4(ep.annotator->rates[k].fn)}};
    a["rates"] = rates;
    j["annotator"] = a;
  }
  if (ep.similarity) {
    j["similarity_annotator"] = {{"id", ep.similarity->id},
                                 {"simulated", true},
                                 {"seed", ep.similarity->seed},
                                 {"base", R4(ep.similarity->options.base)},
                                 {"signal", R4(ep.similarity->options.signal)},
                                 {"noise", R4(ep.similarity->options.noise)},
                                 {"concept_bias", R4(ep.similarity->options.concept_bias)}};
  }
  if (!ep.final_state.empty()) j["final_state"] = ep.final_state;
  j["goal_reached"] = ep.goal_reached;
  OJson skills = OJson::array();
  for (const SkillWindow& w : ep.windows)
    skills.push_back({{"step", w.step}, {"skill", w.skill}, {"first_frame", w.first_frame}, {"num_frames", w.num_frames()}});
  j["skills"] = skills;
  OJson frames = OJson::array();
  for (const SkillWindow& w : ep.windows) {
    for (int f = 0; f < w.num_frames(); ++f) {
      OJson fj;
      const int index = w.first_frame + f;
      fj["index"] = index;
      fj["step"] = w.step;
      if (ep.storage != FrameStorage::kNone) fj["file"] = FrameFileName(index, extension);
      if (static_cast<size_t>(f) < w.labels.size()) fj["labels"] = w.labels[f];
      if (static_cast<size_t>(f) < w.truth.size()) {
        fj["truth"] = w.truth[f].value;
        OJson sal = OJson::array();
        for (float s : w.truth[f].salience) sal.push_back(std::round(s * 100.f) / 100.f);
        fj["salience"] = sal;
      }
      if (static_cast<size_t>(f) < w.similarity.size()) {
        OJson sim = OJson::array();
        for (float s : w.similarity[f]) sim.push_back(R4(s));
        fj["similarity"] = sim;
      }
      frames.push_back(fj);
    }
  }
  j["frames"] = frames;
  return j;
}

absl::Status WriteEpisodeDir(const Episode& ep, const std::string& dir, const EpisodeWriteOptions& options) {
  const std::string ext = options.format == image::ImageFormat::kJpeg ? "jpg" : "png";
  if (options.format == image::ImageFormat::kUnknown)
    return absl::InvalidArgumentError("EpisodeWriteOptions::format must be PNG or JPEG");
  std::error_code ec;
  fs::create_directories(fs::path(dir) / "frames", ec);
  if (ec) return absl::InternalError(absl::StrCat("cannot create ", dir, "/frames: ", ec.message()));
  if (ep.storage != FrameStorage::kNone) {
    image::EncodeOptions eo;
    eo.format = options.format;
    eo.jpeg_quality = options.jpeg_quality;
    eo.png_compression = options.png_compression;
    for (const SkillWindow& w : ep.windows) {
      if (static_cast<int>(w.frames.size()) != w.num_frames())
        return absl::InvalidArgumentError(absl::StrCat("window ", w.step, " (", w.skill, ") has ", w.frames.size(),
                                                       " images for ", w.num_frames(), " frames"));
      for (int f = 0; f < w.num_frames(); ++f) {
        ASSIGN_OR_RETURN(std::string bytes, image::EncodeImage(w.frames[f], eo));
        RETURN_IF_ERROR(util::WriteFile((fs::path(dir) / FrameFileName(w.first_frame + f, ext)).string(), bytes));
      }
    }
  }
  return util::WriteFile((fs::path(dir) / "episode.json").string(), EpisodeToJson(ep, ext).dump(1) + "\n");
}

// Long by design: reads the manifest's fields in file order, each with its own error naming the
// field and file; one reading of the format in one place.
absl::StatusOr<Episode> EpisodeFromJson(const Json& j, const std::string& source) {
  if (!j.is_object()) return Bad(source, "", "the top level must be a JSON object");
  ASSIGN_OR_RETURN(std::string format, String(j, "format", source, ""));
  if (format != kEpisodeFormat)
    return Bad(source, "format", absl::StrCat("expected \"", kEpisodeFormat, "\", got \"", format, "\""));
  ASSIGN_OR_RETURN(int64_t version, Integer(j, "version", source, ""));
  if (version != kEpisodeFormatVersion)
    return Bad(source, "version", absl::StrCat("version ", version, " is not supported (this reader knows version ",
                                               kEpisodeFormatVersion, ")"));
  Episode ep;
  ASSIGN_OR_RETURN(std::string task, String(j, "task", source, ""));
  auto spec_or = FindTask(task);
  if (!spec_or.ok()) return Bad(source, "task", std::string(spec_or.status().message()));
  const TaskSpec& spec = **spec_or;
  ep.task = spec.id;
  ASSIGN_OR_RETURN(std::string split, String(j, "split", source, ""));
  auto split_or = ParseSplit(split);
  if (!split_or.ok()) return Bad(source, "split", std::string(split_or.status().message()));
  ep.split = *split_or;
  ASSIGN_OR_RETURN(const Json* seed, Field(j, "seed", source, "", /*required=*/false));
  if (seed != nullptr) {
    if (!seed->is_number_unsigned() && !(seed->is_number_integer() && seed->get<int64_t>() >= 0))
      return Bad(source, "seed", "must be a non-negative integer");
    ep.seed = seed->get<uint64_t>();
  }
  if (auto wf = j.find("window_frames"); wf != j.end() && (!wf->is_number_integer() || wf->get<int>() <= 0))
    return Bad(source, "window_frames", "must be a positive integer");

  // Concepts: exactly the task's set, in its order.
  ASSIGN_OR_RETURN(const Json* cj, Field(j, "concepts", source, ""));
  if (!cj->is_array()) return Bad(source, "concepts", "must be an array of names");
  for (size_t k = 0; k < cj->size(); ++k) {
    if (!(*cj)[k].is_string()) return Bad(source, absl::StrCat("concepts[", k, "]"), "must be a string");
    const std::string name = (*cj)[k].get<std::string>();
    if (spec.ConceptIndex(name) < 0)
      return Bad(source, absl::StrCat("concepts[", k, "]"),
                 absl::StrCat("unknown concept '", name, "' for task ", spec.id, " (its concepts: ",
                              absl::StrJoin(spec.concepts, ", "), ")"));
    ep.concepts.push_back(name);
  }
  if (ep.concepts != spec.concepts)
    return Bad(source, "concepts",
               absl::StrCat("must be the ", spec.num_concepts(), " concepts of task ", spec.id,
                            " in the paper's order; got ", ep.concepts.size(), " names in another order or with gaps"));
  const size_t m = ep.concepts.size();

  ASSIGN_OR_RETURN(const Json* img, Field(j, "image", source, ""));
  ASSIGN_OR_RETURN(std::string storage, String(*img, "storage", source, "image"));
  if (storage == "crop") ep.storage = FrameStorage::kCropped;
  else if (storage == "full") ep.storage = FrameStorage::kFull;
  else if (storage == "none") ep.storage = FrameStorage::kNone;
  else return Bad(source, "image.storage", absl::StrCat("expected crop, full or none, got '", storage, "'"));
  ASSIGN_OR_RETURN(int64_t width, Integer(*img, "width", source, "image"));
  ASSIGN_OR_RETURN(int64_t height, Integer(*img, "height", source, "image"));
  if (ep.storage != FrameStorage::kNone && (width <= 0 || height <= 0))
    return Bad(source, "image", absl::StrCat("frame size must be positive, got ", width, "x", height));
  ep.frame_width = static_cast<int>(width);
  ep.frame_height = static_cast<int>(height);
  ASSIGN_OR_RETURN(const Json* crop, Field(*img, "crop", source, "image"));
  ASSIGN_OR_RETURN(int64_t cx, Integer(*crop, "x", source, "image.crop"));
  ASSIGN_OR_RETURN(int64_t cy, Integer(*crop, "y", source, "image.crop"));
  ASSIGN_OR_RETURN(int64_t cs, Integer(*crop, "side", source, "image.crop"));
  ep.crop = {static_cast<int>(cx), static_cast<int>(cy), static_cast<int>(cs)};

  if (auto p = j.find("provenance"); p != j.end() && p->is_object()) {
    if (auto s = p->find("source"); s != p->end() && s->is_string()) ep.provenance.source = s->get<std::string>();
    if (auto s = p->find("generator"); s != p->end() && s->is_string()) ep.provenance.generator = s->get<std::string>();
    if (auto s = p->find("generator_version"); s != p->end() && s->is_number_integer())
      ep.provenance.generator_version = s->get<int>();
    if (auto s = p->find("note"); s != p->end() && s->is_string()) ep.provenance.note = s->get<std::string>();
  }
  if (auto v = j.find("variation"); v != j.end() && !v->is_null()) {
    ASSIGN_OR_RETURN(Variation var, VariationFromJson(*v, source));
    var.split = ep.split;
    var.seed = ep.seed;
    ep.variation = var;
  }
  if (auto a = j.find("annotator"); a != j.end() && !a->is_null()) {
    AnnotatorInfo info;
    ASSIGN_OR_RETURN(info.id, String(*a, "id", source, "annotator"));
    if (auto k = a->find("kind"); k != a->end() && k->is_string()) info.kind = k->get<std::string>();
    if (auto k = a->find("seed"); k != a->end() && k->is_number_integer()) info.seed = k->get<uint64_t>();
    if (auto k = a->find("labelled_frames"); k != a->end() && k->is_string()) info.labelled_frames = k->get<std::string>();
    if (auto k = a->find("uncertain_miss"); k != a->end() && k->is_number()) info.uncertain_miss = k->get<double>();
    if (auto r = a->find("rates"); r != a->end() && r->is_object()) {
      info.rates.assign(m, ConceptRates{});
      for (auto it = r->begin(); it != r->end(); ++it) {
        const int k = spec.ConceptIndex(it.key());
        if (k < 0) return Bad(source, "annotator.rates", absl::StrCat("unknown concept '", it.key(), "'"));
        ASSIGN_OR_RETURN(info.rates[k].fp, Number(it.value(), "fp", source, "annotator.rates." + it.key()));
        ASSIGN_OR_RETURN(info.rates[k].fn, Number(it.value(), "fn", source, "annotator.rates." + it.key()));
      }
    }
    ep.annotator = info;
  }
  if (auto s = j.find("similarity_annotator"); s != j.end() && !s->is_null()) {
    SimilarityInfo info;
    ASSIGN_OR_RETURN(info.id, String(*s, "id", source, "similarity_annotator"));
    if (auto k = s->find("seed"); k != s->end() && k->is_number_integer()) info.seed = k->get<uint64_t>();
    if (auto k = s->find("base"); k != s->end() && k->is_number()) info.options.base = k->get<float>();
    if (auto k = s->find("signal"); k != s->end() && k->is_number()) info.options.signal = k->get<float>();
    if (auto k = s->find("noise"); k != s->end() && k->is_number()) info.options.noise = k->get<float>();
    if (auto k = s->find("concept_bias"); k != s->end() && k->is_number()) info.options.concept_bias = k->get<float>();
    info.options.id = info.id;
    ep.similarity = info;
  }
  if (auto s = j.find("final_state"); s != j.end() && s->is_string()) ep.final_state = s->get<std::string>();
  if (auto s = j.find("goal_reached"); s != j.end() && s->is_boolean()) ep.goal_reached = s->get<bool>();

  // Skill windows must tile the frames in order.
  ASSIGN_OR_RETURN(const Json* sj, Field(j, "skills", source, ""));
  if (!sj->is_array() || sj->empty()) return Bad(source, "skills", "must be a non-empty array");
  int expected_first = 0;
  std::vector<int> window_frames;
  for (size_t i = 0; i < sj->size(); ++i) {
    const std::string where = absl::StrCat("skills[", i, "]");
    SkillWindow w;
    ASSIGN_OR_RETURN(w.skill, String((*sj)[i], "skill", source, where));
    if (spec.SkillIndex(w.skill) < 0)
      return Bad(source, where, absl::StrCat("unknown skill '", w.skill, "' for task ", spec.id, " (its library: ",
                                             absl::StrJoin(spec.skills, "; "), ")"));
    ASSIGN_OR_RETURN(int64_t first, Integer((*sj)[i], "first_frame", source, where));
    ASSIGN_OR_RETURN(int64_t n, Integer((*sj)[i], "num_frames", source, where));
    if (first != expected_first)
      return Bad(source, where, absl::StrCat("first_frame is ", first, " but the previous windows end at ", expected_first));
    if (n <= 0) return Bad(source, where, absl::StrCat("num_frames must be positive, got ", n));
    w.step = static_cast<int>(i);
    w.first_frame = static_cast<int>(first);
    w.length = static_cast<int>(n);
    expected_first += static_cast<int>(n);
    window_frames.push_back(static_cast<int>(n));
    ep.windows.push_back(std::move(w));
  }
  if (auto nf = j.find("num_frames"); nf != j.end() && nf->is_number_integer() && nf->get<int>() != expected_first)
    return Bad(source, "num_frames", absl::StrCat("says ", nf->get<int>(), " but the skill windows cover ", expected_first));

  ASSIGN_OR_RETURN(const Json* fj, Field(j, "frames", source, ""));
  if (!fj->is_array()) return Bad(source, "frames", "must be an array");
  if (static_cast<int>(fj->size()) != expected_first)
    return Bad(source, "frames", absl::StrCat("frame count mismatch: ", fj->size(), " frame entries, the skill windows cover ",
                                              expected_first));
  size_t frame = 0;
  for (size_t wi = 0; wi < ep.windows.size(); ++wi) {
    SkillWindow& w = ep.windows[wi];
    for (int f = 0; f < window_frames[wi]; ++f, ++frame) {
      const std::string where = absl::StrCat("frames[", frame, "]");
      const Json& e = (*fj)[frame];
      ASSIGN_OR_RETURN(int64_t index, Integer(e, "index", source, where));
      if (index != static_cast<int64_t>(frame)) return Bad(source, where, absl::StrCat("index is ", index, ", expected ", frame));
      if (auto st = e.find("step"); st != e.end() && (!st->is_number_integer() || st->get<int>() != w.step))
        return Bad(source, where, absl::StrCat("step must be ", w.step, " (frame ", frame, " lies in window ", w.step, ")"));
      const bool has_labels = e.contains("labels"), has_truth = e.contains("truth"), has_sim = e.contains("similarity");
      if (frame > 0) {
        const Json& first = (*fj)[0];
        if (has_labels != first.contains("labels") || has_truth != first.contains("truth") ||
            has_sim != first.contains("similarity"))
          return Bad(source, where, "labels / truth / similarity must be present on every frame or on none");
      }
      if (has_labels) {
        ASSIGN_OR_RETURN(auto y, Vector<uint8_t>(e, "labels", m, source, where, true));
        w.labels.push_back(std::move(y));
      }
      if (has_truth) {
        ConceptTruth t;
        ASSIGN_OR_RETURN(t.value, Vector<uint8_t>(e, "truth", m, source, where, true));
        if (e.contains("salience")) {
          ASSIGN_OR_RETURN(t.salience, Vector<float>(e, "salience", m, source, where, false));
        } else {
          t.salience.assign(m, 1.f);
        }
        w.truth.push_back(std::move(t));
      }
      if (has_sim) {
        ASSIGN_OR_RETURN(auto s, Vector<float>(e, "similarity", m, source, where, false));
        w.similarity.push_back(std::move(s));
      }
      if (ep.storage != FrameStorage::kNone) {
        RETURN_IF_ERROR(String(e, "file", source, where).status());
      }
    }
  }
  return ep;
}

absl::StatusOr<Episode> ReadEpisodeDir(const std::string& dir, const EpisodeReadOptions& options) {
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) return absl::NotFoundError(absl::StrCat("episode directory ", dir, " does not exist"));
  const std::string meta = (fs::path(dir) / "episode.json").string();
  if (!fs::exists(meta, ec))
    return absl::NotFoundError(absl::StrCat("episode directory ", dir, " has no episode.json"));
  ASSIGN_OR_RETURN(std::string text, util::ReadFile(meta));
  Json j = Json::parse(text, nullptr, /*allow_exceptions=*/false);
  if (j.is_discarded()) {
    // Re-parse with exceptions only to get the position for the message.
    std::string why = "malformed JSON";
    try {
      const Json again = Json::parse(text);
      (void)again;
    } catch (const Json::parse_error& e) {
      why = e.what();
    }
    return absl::InvalidArgumentError(absl::StrCat(meta, ": bad JSON: ", why));
  }
  ASSIGN_OR_RETURN(Episode ep, EpisodeFromJson(j, meta));
  if (ep.storage == FrameStorage::kNone) return ep;
  const Json& frames = j["frames"];
  size_t frame = 0;
  for (SkillWindow& w : ep.windows) {
    for (int f = 0; f < w.num_frames(); ++f, ++frame) {
      const std::string rel = frames[frame]["file"].get<std::string>();
      const std::string path = (fs::path(dir) / rel).string();
      if (!fs::exists(path, ec))
        return absl::NotFoundError(absl::StrCat(meta, ": frames[", frame, "]: frame file ", path,
                                                " is missing (episode.json lists ", frames.size(), " frames)"));
      if (!options.load_frames) continue;
      ASSIGN_OR_RETURN(std::string bytes, util::ReadFile(path));
      auto decoded = image::DecodeImage(bytes);
      if (!decoded.ok()) return absl::InvalidArgumentError(absl::StrCat(path, ": ", decoded.status().message()));
      if (decoded->cols != ep.frame_width || decoded->rows != ep.frame_height)
        return absl::InvalidArgumentError(absl::StrCat(path, ": image is ", decoded->cols, "x", decoded->rows,
                                                       ", episode.json declares ", ep.frame_width, "x", ep.frame_height));
      w.frames.push_back(*std::move(decoded));
    }
  }
  return ep;
}

}  // namespace concepttree::sim
