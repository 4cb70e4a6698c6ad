#include "common/recording/episode_dir.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "common/recording/json_fields.h"
#include "common/util/csv.h"
#include "common/util/status_macros.h"

namespace concepttree::recording {
namespace {

namespace fs = std::filesystem;
using json::Bad;
using json::Field;
using json::Integer;
using json::Number;
using json::Round4;
using json::String;
using Json = nlohmann::json;
using OJson = nlohmann::ordered_json;

// The simulator's sections, passed through as written.
constexpr const char* kSimulatorSections[] = {"variation", "similarity_annotator"};

OJson AnnotatorToJson(const AnnotatorRecord& a, const std::vector<std::string>& concepts) {
  OJson j;
  j["id"] = a.id;
  j["kind"] = a.kind;
  if (a.kind == "simulated") j["simulated"] = true;
  j["seed"] = a.seed;
  j["labelled_frames"] = a.labelled_frames;
  j["uncertain_miss"] = Round4(a.uncertain_miss);
  if (!a.model.empty()) j["model"] = a.model;
  OJson rates = OJson::object();
  for (size_t k = 0; k < a.rates.size() && k < concepts.size(); ++k)
    rates[concepts[k]] = {{"fp", Round4(a.rates[k].fp)}, {"fn", Round4(a.rates[k].fn)}};
  j["rates"] = rates;
  return j;
}

OJson FramesToJson(const Recording& rec, const std::string& extension) {
  OJson frames = OJson::array();
  for (const RecordedWindow& w : rec.windows) {
    for (int f = 0; f < w.num_frames; ++f) {
      OJson fj;
      const int index = w.first_frame + f;
      const auto at = static_cast<size_t>(f);
      fj["index"] = index;
      fj["step"] = w.step;
      if (rec.storage != FrameStorage::kNone) fj["file"] = FrameFileName(index, extension);
      if (at < w.labels.size()) fj["labels"] = w.labels[at];
      if (at < w.truth.size()) fj["truth"] = w.truth[at];
      if (at < w.salience.size()) {
        OJson sal = OJson::array();
        for (float s : w.salience[at]) sal.push_back(std::round(s * 100.f) / 100.f);
        fj["salience"] = sal;
      }
      if (at < w.similarity.size()) {
        OJson sim = OJson::array();
        for (float s : w.similarity[at]) sim.push_back(Round4(s));
        fj["similarity"] = sim;
      }
      frames.push_back(fj);
    }
  }
  return frames;
}

// format, version, task, split, seed, window length and the concepts, checked against the
// task's vocabulary when there is one; the skills are checked later against `*vocab`.
absl::Status ReadHeader(const Json& j, const std::string& source, const VocabularyLookup& lookup, Recording* rec,
                        std::optional<TaskVocabulary>* vocab) {
  if (!j.is_object()) return Bad(source, "", "the top level must be a JSON object");
  ASSIGN_OR_RETURN(std::string format, String(j, "format", source, ""));
  if (format != kEpisodeFormat)
    return Bad(source, "format", absl::StrCat("expected \"", kEpisodeFormat, "\", got \"", format, "\""));
  ASSIGN_OR_RETURN(int64_t version, Integer(j, "version", source, ""));
  if (version != kEpisodeFormatVersion)
    return Bad(source, "version", absl::StrCat("version ", version, " is not supported (this reader knows version ",
                                               kEpisodeFormatVersion, ")"));
  ASSIGN_OR_RETURN(rec->task, String(j, "task", source, ""));
  if (rec->task.empty()) return Bad(source, "task", "must not be empty");
  if (lookup) {
    absl::StatusOr<TaskVocabulary> v = lookup(rec->task);
    if (!v.ok()) return absl::Status(v.status().code(), absl::StrCat(source, ": task: ", v.status().message()));
    *vocab = *std::move(v);
  }
  ASSIGN_OR_RETURN(rec->split, String(j, "split", source, ""));
  if (rec->split != "train" && rec->split != "test")
    return Bad(source, "split", absl::StrCat("unknown split '", rec->split, "' (expected train or test)"));
  ASSIGN_OR_RETURN(const Json* seed, Field(j, "seed", source, "", /*required=*/false));
  if (seed != nullptr) {
    if (!seed->is_number_unsigned() && !(seed->is_number_integer() && seed->get<int64_t>() >= 0))
      return Bad(source, "seed", "must be a non-negative integer");
    rec->seed = seed->get<uint64_t>();
  }
  if (auto wf = j.find("window_frames"); wf != j.end()) {
    if (!wf->is_number_integer() || wf->get<int>() <= 0) return Bad(source, "window_frames", "must be a positive integer");
    rec->window_frames = wf->get<int>();
  }
  if (auto hz = j.find("frame_rate_hz"); hz != j.end() && hz->is_number()) rec->frame_rate_hz = hz->get<double>();

  ASSIGN_OR_RETURN(const Json* cj, Field(j, "concepts", source, ""));
  if (!cj->is_array()) return Bad(source, "concepts", "must be an array of names");
  for (size_t k = 0; k < cj->size(); ++k) {
    if (!(*cj)[k].is_string()) return Bad(source, absl::StrCat("concepts[", k, "]"), "must be a string");
    const std::string name = (*cj)[k].get<std::string>();
    if (*vocab && std::find((*vocab)->concepts.begin(), (*vocab)->concepts.end(), name) == (*vocab)->concepts.end())
      return Bad(source, absl::StrCat("concepts[", k, "]"),
                 absl::StrCat("unknown concept '", name, "' for task ", rec->task, " (its concepts: ",
                              absl::StrJoin((*vocab)->concepts, ", "), ")"));
    rec->concepts.push_back(name);
  }
  if (*vocab && rec->concepts != (*vocab)->concepts)
    return Bad(source, "concepts",
               absl::StrCat("must be the ", (*vocab)->concepts.size(), " concepts of task ", rec->task,
                            " in the task's order; got ", rec->concepts.size(), " names in another order or with gaps"));
  return absl::OkStatus();
}

absl::Status ReadImage(const Json& j, const std::string& source, Recording* rec) {
  ASSIGN_OR_RETURN(const Json* img, Field(j, "image", source, ""));
  ASSIGN_OR_RETURN(std::string storage, String(*img, "storage", source, "image"));
  if (storage == "crop") rec->storage = FrameStorage::kCropped;
  else if (storage == "full") rec->storage = FrameStorage::kFull;
  else if (storage == "none") rec->storage = FrameStorage::kNone;
  else return Bad(source, "image.storage", absl::StrCat("expected crop, full or none, got '", storage, "'"));
  ASSIGN_OR_RETURN(int64_t width, Integer(*img, "width", source, "image"));
  ASSIGN_OR_RETURN(int64_t height, Integer(*img, "height", source, "image"));
  if (rec->storage != FrameStorage::kNone && (width <= 0 || height <= 0))
    return Bad(source, "image", absl::StrCat("frame size must be positive, got ", width, "x", height));
  rec->frame_width = static_cast<int>(width);
  rec->frame_height = static_cast<int>(height);
  if (auto sw = img->find("source_width"); sw != img->end() && sw->is_number_integer()) rec->source_width = sw->get<int>();
  if (auto sh = img->find("source_height"); sh != img->end() && sh->is_number_integer())
    rec->source_height = sh->get<int>();
  ASSIGN_OR_RETURN(const Json* crop, Field(*img, "crop", source, "image"));
  ASSIGN_OR_RETURN(int64_t cx, Integer(*crop, "x", source, "image.crop"));
  ASSIGN_OR_RETURN(int64_t cy, Integer(*crop, "y", source, "image.crop"));
  ASSIGN_OR_RETURN(int64_t cs, Integer(*crop, "side", source, "image.crop"));
  rec->crop = {static_cast<int>(cx), static_cast<int>(cy), static_cast<int>(cs)};
  return absl::OkStatus();
}

// provenance, annotator, the simulator's sections, final state and goal.
absl::Status ReadDescription(const Json& j, const std::string& source, Recording* rec) {
  if (auto p = j.find("provenance"); p != j.end() && p->is_object()) {
    if (auto s = p->find("source"); s != p->end() && s->is_string()) rec->provenance.source = s->get<std::string>();
    if (auto s = p->find("generator"); s != p->end() && s->is_string()) rec->provenance.generator = s->get<std::string>();
    if (auto s = p->find("generator_version"); s != p->end() && s->is_number_integer())
      rec->provenance.generator_version = s->get<int>();
    if (auto s = p->find("note"); s != p->end() && s->is_string()) rec->provenance.note = s->get<std::string>();
  }
  if (auto a = j.find("annotator"); a != j.end() && !a->is_null()) {
    AnnotatorRecord info;
    ASSIGN_OR_RETURN(info.id, String(*a, "id", source, "annotator"));
    if (auto k = a->find("kind"); k != a->end() && k->is_string()) info.kind = k->get<std::string>();
    if (auto k = a->find("seed"); k != a->end() && k->is_number_integer()) info.seed = k->get<uint64_t>();
    if (auto k = a->find("labelled_frames"); k != a->end() && k->is_string()) info.labelled_frames = k->get<std::string>();
    if (auto k = a->find("uncertain_miss"); k != a->end() && k->is_number()) info.uncertain_miss = k->get<double>();
    if (auto k = a->find("model"); k != a->end() && k->is_string()) info.model = k->get<std::string>();
    if (auto r = a->find("rates"); r != a->end() && r->is_object()) {
      info.rates.assign(rec->concepts.size(), AnnotatorRecord::ErrorRates{});
      for (auto it = r->begin(); it != r->end(); ++it) {
        const auto at = std::find(rec->concepts.begin(), rec->concepts.end(), it.key());
        if (at == rec->concepts.end())
          return Bad(source, "annotator.rates", absl::StrCat("unknown concept '", it.key(), "'"));
        auto& rates = info.rates[static_cast<size_t>(at - rec->concepts.begin())];
        ASSIGN_OR_RETURN(rates.fp, Number(it.value(), "fp", source, "annotator.rates." + it.key()));
        ASSIGN_OR_RETURN(rates.fn, Number(it.value(), "fn", source, "annotator.rates." + it.key()));
      }
    }
    rec->annotator = info;
  }
  for (const char* section : kSimulatorSections)
    if (auto s = j.find(section); s != j.end() && !s->is_null()) rec->simulator[section] = *s;
  if (auto s = j.find("final_state"); s != j.end() && s->is_string()) rec->final_state = s->get<std::string>();
  if (auto s = j.find("goal_reached"); s != j.end() && s->is_boolean()) rec->goal_reached = s->get<bool>();
  return absl::OkStatus();
}

// Skill windows must tile the frames in order; skills are the task's when it is known.
absl::Status ReadWindows(const Json& j, const std::string& source, const std::optional<TaskVocabulary>& vocab,
                         Recording* rec) {
  ASSIGN_OR_RETURN(const Json* sj, Field(j, "skills", source, ""));
  if (!sj->is_array() || sj->empty()) return Bad(source, "skills", "must be a non-empty array");
  int expected_first = 0;
  for (size_t i = 0; i < sj->size(); ++i) {
    const std::string where = absl::StrCat("skills[", i, "]");
    RecordedWindow w;
    ASSIGN_OR_RETURN(w.skill, String((*sj)[i], "skill", source, where));
    if (vocab && std::find(vocab->skills.begin(), vocab->skills.end(), w.skill) == vocab->skills.end())
      return Bad(source, where, absl::StrCat("unknown skill '", w.skill, "' for task ", rec->task, " (its library: ",
                                             absl::StrJoin(vocab->skills, "; "), ")"));
    ASSIGN_OR_RETURN(int64_t first, Integer((*sj)[i], "first_frame", source, where));
    ASSIGN_OR_RETURN(int64_t n, Integer((*sj)[i], "num_frames", source, where));
    if (first != expected_first)
      return Bad(source, where, absl::StrCat("first_frame is ", first, " but the previous windows end at ", expected_first));
    if (n <= 0 || n > (1 << 20)) return Bad(source, where, absl::StrCat("num_frames must be in [1, 2^20], got ", n));
    w.step = static_cast<int>(i);
    w.first_frame = static_cast<int>(first);
    w.num_frames = static_cast<int>(n);
    expected_first += static_cast<int>(n);
    rec->windows.push_back(std::move(w));
  }
  if (auto nf = j.find("num_frames"); nf != j.end() && nf->is_number_integer() && nf->get<int>() != expected_first)
    return Bad(source, "num_frames", absl::StrCat("says ", nf->get<int>(), " but the skill windows cover ", expected_first));
  return absl::OkStatus();
}

// One entry of frames[]: index, step, its label / truth / similarity vectors and its file.
absl::Status ReadFrame(const Json& e, const Json& first, size_t frame, const std::string& source, size_t m,
                       FrameStorage storage, RecordedWindow* w) {
  const std::string where = absl::StrCat("frames[", frame, "]");
  ASSIGN_OR_RETURN(int64_t index, Integer(e, "index", source, where));
  if (index != static_cast<int64_t>(frame)) return Bad(source, where, absl::StrCat("index is ", index, ", expected ", frame));
  if (auto st = e.find("step"); st != e.end() && (!st->is_number_integer() || st->get<int>() != w->step))
    return Bad(source, where, absl::StrCat("step must be ", w->step, " (frame ", frame, " lies in window ", w->step, ")"));
  const bool has_labels = e.contains("labels"), has_truth = e.contains("truth"), has_sim = e.contains("similarity");
  if (has_labels != first.contains("labels") || has_truth != first.contains("truth") ||
      has_sim != first.contains("similarity"))
    return Bad(source, where, "labels / truth / similarity must be present on every frame or on none");
  if (has_labels) {
    ASSIGN_OR_RETURN(auto y, json::BinaryVector(e, "labels", m, source, where));
    w->labels.push_back(std::move(y));
  }
  if (has_truth) {
    ASSIGN_OR_RETURN(auto t, json::BinaryVector(e, "truth", m, source, where));
    w->truth.push_back(std::move(t));
    if (e.contains("salience")) {
      ASSIGN_OR_RETURN(auto s, json::NumberVector(e, "salience", m, source, where));
      w->salience.push_back(std::move(s));
    } else {
      w->salience.emplace_back(m, 1.f);
    }
  }
  if (has_sim) {
    ASSIGN_OR_RETURN(auto s, json::NumberVector(e, "similarity", m, source, where));
    w->similarity.push_back(std::move(s));
  }
  if (storage == FrameStorage::kNone) return absl::OkStatus();
  ASSIGN_OR_RETURN(std::string file, String(e, "file", source, where));
  const fs::path rel = fs::path(file).lexically_normal();
  if (file.empty() || rel.is_absolute() || rel.empty() || *rel.begin() == "..")
    return Bad(source, where, absl::StrCat("file '", file, "' must be a path inside the episode directory"));
  w->files.push_back(rel.string());
  return absl::OkStatus();
}

absl::Status ReadFrames(const Json& j, const std::string& source, Recording* rec) {
  ASSIGN_OR_RETURN(const Json* fj, Field(j, "frames", source, ""));
  if (!fj->is_array()) return Bad(source, "frames", "must be an array");
  if (static_cast<int>(fj->size()) != rec->num_frames())
    return Bad(source, "frames", absl::StrCat("frame count mismatch: ", fj->size(), " frame entries, the skill windows cover ",
                                              rec->num_frames()));
  size_t frame = 0;
  for (RecordedWindow& w : rec->windows)
    for (int f = 0; f < w.num_frames; ++f, ++frame)
      RETURN_IF_ERROR(ReadFrame((*fj)[frame], (*fj)[0], frame, source, rec->concepts.size(), rec->storage, &w));
  return absl::OkStatus();
}

absl::StatusOr<Json> ParseManifest(const std::string& meta) {
  ASSIGN_OR_RETURN(std::string text, util::ReadFile(meta));
  Json j = Json::parse(text, nullptr, /*allow_exceptions=*/false);
  if (!j.is_discarded()) return j;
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

}  // namespace

std::string_view FrameStorageName(FrameStorage s) {
  switch (s) {
    case FrameStorage::kCropped: return "crop";
    case FrameStorage::kFull: return "full";
    case FrameStorage::kNone: return "none";
  }
  return "?";
}

int Recording::num_frames() const {
  int n = 0;
  for (const RecordedWindow& w : windows) n += w.num_frames;
  return n;
}

std::string FrameFileName(int index, const std::string& extension) {
  char buf[48];
  std::snprintf(buf, sizeof(buf), "frames/%06d.%s", index, extension.c_str());
  return buf;
}

OJson RecordingToJson(const Recording& rec, const std::string& extension) {
  OJson j;
  j["format"] = kEpisodeFormat;
  j["version"] = kEpisodeFormatVersion;
  j["task"] = rec.task;
  j["split"] = rec.split;
  j["seed"] = rec.seed;
  j["frame_rate_hz"] = rec.frame_rate_hz;
  j["window_frames"] = rec.window_frames;
  j["num_frames"] = rec.num_frames();
  j["concepts"] = rec.concepts;
  OJson img;
  img["storage"] = std::string(FrameStorageName(rec.storage));
  img["format"] = rec.storage == FrameStorage::kNone ? "none" : extension;
  img["width"] = rec.frame_width;
  img["height"] = rec.frame_height;
  img["source_width"] = rec.source_width;
  img["source_height"] = rec.source_height;
  img["crop"] = {{"x", rec.crop.x}, {"y", rec.crop.y}, {"side", rec.crop.side}};
  img["resize"] = "opencv INTER_AREA";
  img["channel_order"] = "RGB";
  j["image"] = img;
  OJson prov;
  prov["source"] = rec.provenance.source;
  prov["generator"] = rec.provenance.generator;
  prov["generator_version"] = rec.provenance.generator_version;
  if (!rec.provenance.note.empty()) prov["note"] = rec.provenance.note;
  j["provenance"] = prov;
  if (rec.simulator.contains("variation")) j["variation"] = rec.simulator["variation"];
  if (rec.annotator) j["annotator"] = AnnotatorToJson(*rec.annotator, rec.concepts);
  if (rec.simulator.contains("similarity_annotator")) j["similarity_annotator"] = rec.simulator["similarity_annotator"];
  if (!rec.final_state.empty()) j["final_state"] = rec.final_state;
  j["goal_reached"] = rec.goal_reached;
  OJson skills = OJson::array();
  for (const RecordedWindow& w : rec.windows)
    skills.push_back({{"step", w.step}, {"skill", w.skill}, {"first_frame", w.first_frame}, {"num_frames", w.num_frames}});
  j["skills"] = skills;
  j["frames"] = FramesToJson(rec, extension);
  return j;
}

absl::StatusOr<Recording> RecordingFromJson(const Json& j, const std::string& source, const VocabularyLookup& vocabulary) {
  Recording rec;
  std::optional<TaskVocabulary> vocab;
  RETURN_IF_ERROR(ReadHeader(j, source, vocabulary, &rec, &vocab));
  RETURN_IF_ERROR(ReadImage(j, source, &rec));
  RETURN_IF_ERROR(ReadDescription(j, source, &rec));
  RETURN_IF_ERROR(ReadWindows(j, source, vocab, &rec));
  RETURN_IF_ERROR(ReadFrames(j, source, &rec));
  return rec;
}

absl::Status WriteEpisodeDir(const Recording& rec, const std::string& dir, const WriteOptions& options) {
  if (options.format == image::ImageFormat::kUnknown)
    return absl::InvalidArgumentError("WriteOptions::format must be PNG or JPEG");
  const std::string ext = options.format == image::ImageFormat::kJpeg ? "jpg" : "png";
  std::error_code ec;
  fs::create_directories(fs::path(dir) / "frames", ec);
  if (ec) return absl::InternalError(absl::StrCat("cannot create ", dir, "/frames: ", ec.message()));
  if (rec.storage != FrameStorage::kNone) {
    image::EncodeOptions eo;
    eo.format = options.format;
    eo.jpeg_quality = options.jpeg_quality;
    eo.png_compression = options.png_compression;
    for (const RecordedWindow& w : rec.windows) {
      if (static_cast<int>(w.images.size()) != w.num_frames)
        return absl::InvalidArgumentError(absl::StrCat("window ", w.step, " (", w.skill, ") has ", w.images.size(),
                                                       " images for ", w.num_frames, " frames"));
      for (int f = 0; f < w.num_frames; ++f) {
        ASSIGN_OR_RETURN(std::string bytes, image::EncodeImage(w.images[static_cast<size_t>(f)], eo));
        RETURN_IF_ERROR(util::WriteFile((fs::path(dir) / FrameFileName(w.first_frame + f, ext)).string(), bytes));
      }
    }
  }
  return util::WriteFile((fs::path(dir) / "episode.json").string(), RecordingToJson(rec, ext).dump(1) + "\n");
}

absl::StatusOr<Recording> ReadEpisodeDir(const std::string& dir, const ReadOptions& options) {
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) return absl::NotFoundError(absl::StrCat("episode directory ", dir, " does not exist"));
  const std::string meta = (fs::path(dir) / "episode.json").string();
  if (!fs::exists(meta, ec)) return absl::NotFoundError(absl::StrCat("episode directory ", dir, " has no episode.json"));
  ASSIGN_OR_RETURN(Json j, ParseManifest(meta));
  ASSIGN_OR_RETURN(Recording rec, RecordingFromJson(j, meta, options.vocabulary));
  if (rec.storage == FrameStorage::kNone) return rec;
  for (RecordedWindow& w : rec.windows) {
    for (int f = 0; f < w.num_frames; ++f) {
      const std::string path = (fs::path(dir) / w.files[static_cast<size_t>(f)]).string();
      if (!fs::exists(path, ec))
        return absl::NotFoundError(absl::StrCat(meta, ": frames[", w.first_frame + f, "]: frame file ", path,
                                                " is missing (episode.json lists ", rec.num_frames(), " frames)"));
      if (!options.load_frames) continue;
      ASSIGN_OR_RETURN(std::string bytes, util::ReadFile(path));
      auto decoded = image::DecodeImage(bytes);
      if (!decoded.ok()) return absl::InvalidArgumentError(absl::StrCat(path, ": ", decoded.status().message()));
      if (decoded->cols != rec.frame_width || decoded->rows != rec.frame_height)
        return absl::InvalidArgumentError(absl::StrCat(path, ": image is ", decoded->cols, "x", decoded->rows,
                                                       ", episode.json declares ", rec.frame_width, "x", rec.frame_height));
      w.images.push_back(*std::move(decoded));
    }
  }
  return rec;
}

}  // namespace concepttree::recording
