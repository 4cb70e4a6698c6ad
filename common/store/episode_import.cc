// Store::ImportEpisodeDir: an episode directory (docs/EPISODE_FORMAT.md, read with
// ct_recording's reader) → one transaction of rows and content-addressed image files.
//
// Two stages. Reading (no lock held) validates the whole directory — format and version,
// windows tiling the frames, label vectors, every frame file present inside the directory —
// against the store's own record of the task: its latest concept set (the episode's concepts,
// in that order) and its skill library (every window's skill). A task the store does not know
// is FAILED_PRECONDITION: `ctree store init-task` (or PutConceptSet + PutSkillLibrary) first.
// Writing (store mutex held, one transaction) reads each frame file's bytes (not decoded,
// stored as they are), stores them content-addressed and inserts the rows; anything failing
// there rolls back and removes the image files this import created.
#include <cctype>
#include <filesystem>
#include <vector>

#include "absl/strings/str_cat.h"
#include "common/recording/episode_dir.h"
#include "common/store/frame_files.h"
#include "common/store/store.h"
#include "common/store/store_internal.h"
#include "common/util/csv.h"
#include "common/util/status_macros.h"
#include "nlohmann/json.hpp"

namespace concepttree::store {
namespace {

// Annotator id under which the simulator's per-frame ground truth is stored.
constexpr char kTruthAnnotator[] = "ground-truth";
// Annotator id of simulated VLM labels, the one TrainingRequest.annotator defaults to
// (trainer.proto); the simulator's own versioned id ("sim-vlm-v1") goes to Label.model.
constexpr char kSimulatedVlmAnnotator[] = "sim-vlm";

struct PlannedFrame {
  std::string file;  // path of the image
  v1::Frame meta;    // everything but the image and the id
  std::vector<uint8_t> labels;  // annotator labels, in concept order (may be empty)
  std::vector<uint8_t> truth;   // simulator ground truth, in concept order (may be empty)
  bool labels_copied = false;   // labels copied from the window's first frame
};

struct ImportPlan {
  v1::Episode episode;
  std::vector<std::string> concepts;  // the episode's concept set (label order)
  std::string annotator;              // id of the labels' annotator
  std::string annotator_model;
  std::vector<PlannedFrame> frames;
};

v1::ImageEncoding EncodingFromFileName(const std::string& file) {
  std::string ext = std::filesystem::path(file).extension().string();
  for (char& c : ext) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  if (ext == ".png") return v1::IMAGE_ENCODING_PNG;
  if (ext == ".jpg" || ext == ".jpeg") return v1::IMAGE_ENCODING_JPEG;
  return v1::IMAGE_ENCODING_UNSPECIFIED;
}

// Width and height from a PNG's IHDR chunk (bytes 16..23, big-endian); false if absent.
bool PngSize(const std::string& bytes, int* width, int* height) {
  if (bytes.size() < 24 || bytes.compare(12, 4, "IHDR") != 0) return false;
  auto be32 = [&](size_t at) {
    return (static_cast<uint32_t>(static_cast<uint8_t>(bytes[at])) << 24) |
           (static_cast<uint32_t>(static_cast<uint8_t>(bytes[at + 1])) << 16) |
           (static_cast<uint32_t>(static_cast<uint8_t>(bytes[at + 2])) << 8) |
           static_cast<uint32_t>(static_cast<uint8_t>(bytes[at + 3]));
  };
  const uint32_t w = be32(16), h = be32(20);
  if (w == 0 || h == 0 || w >= (1u << 24) || h >= (1u << 24)) return false;
  *width = static_cast<int>(w);
  *height = static_cast<int>(h);
  return true;
}

std::string ProvenanceJson(const recording::Recording& rec, const std::string& path) {
  nlohmann::ordered_json j;
  j["source"] = rec.provenance.source;
  j["generator"] = rec.provenance.generator;
  j["generator_version"] = rec.provenance.generator_version;
  if (!rec.provenance.note.empty()) j["note"] = rec.provenance.note;
  j["imported_from"] = path;
  j["image_storage"] = std::string(recording::FrameStorageName(rec.storage));
  if (!rec.final_state.empty()) j["goal_reached"] = rec.goal_reached;
  return j.dump();
}

// Frame `f` of window `w`: its file (checked by the reader to lie inside `dir`), its
// metadata and its label vectors. `source` is episode.json's path.
absl::StatusOr<PlannedFrame> PlanFrame(const std::filesystem::path& dir, const std::string& source,
                                       const recording::Recording& rec, const recording::RecordedWindow& w, int f) {
  const int index = w.first_frame + f;
  const auto at = static_cast<size_t>(f);
  const std::string& rel = w.files[at];
  PlannedFrame pf;
  pf.file = (dir / rel).string();
  v1::Frame& m = pf.meta;
  m.set_encoding(EncodingFromFileName(rel));
  if (m.encoding() == v1::IMAGE_ENCODING_UNSPECIFIED)
    return absl::InvalidArgumentError(
        absl::StrCat(source, ": frames[", index, "]: file '", rel, "' is neither .png nor .jpg"));
  m.set_camera_id("side");
  m.set_sequence(index);
  m.set_step(w.step);
  m.set_window_index(f);
  m.set_width(rec.frame_width);
  m.set_height(rec.frame_height);
  if (rec.storage == recording::FrameStorage::kCropped) {  // full camera frames are not cropped yet
    m.mutable_crop()->set_x(rec.crop.x);
    m.mutable_crop()->set_y(rec.crop.y);
    m.mutable_crop()->set_side(rec.crop.side);
    m.mutable_crop()->set_output_size(rec.frame_width);
  }
  if (at < w.labels.size()) pf.labels = w.labels[at];
  if (at < w.truth.size()) pf.truth = w.truth[at];
  return pf;
}

// Who labelled the frames: the store's annotator id and model for them.
void PlanAnnotator(const std::optional<recording::AnnotatorRecord>& a, ImportPlan* plan) {
  if (a && a->kind == "simulated") {
    plan->annotator = kSimulatedVlmAnnotator;
    plan->annotator_model = a->id;
  } else if (a) {
    plan->annotator = a->id;         // e.g. "openai"
    plan->annotator_model = a->kind;  // e.g. "gpt-5.1"
  } else {
    plan->annotator = "unknown-annotator";
  }
}

// Reads and validates the directory against the store's task (see the top of this file),
// then lays out the rows to write. Frame images are not decoded: the store keeps the
// files' bytes as they are.
absl::StatusOr<ImportPlan> ReadPlan(const std::filesystem::path& dir, const recording::VocabularyLookup& vocabulary) {
  ASSIGN_OR_RETURN(recording::Recording rec,
                   recording::ReadEpisodeDir(dir.string(), {.load_frames = false, .vocabulary = vocabulary}));
  const std::string source = (dir / "episode.json").string();
  if (rec.storage == recording::FrameStorage::kNone)
    return absl::InvalidArgumentError(absl::StrCat(
        source, ": image.storage is \"none\"; the store imports episodes with their frames (labels hang on frames)"));
  ImportPlan plan;
  v1::Episode& out = plan.episode;
  out.set_task(rec.task);
  out.set_split(rec.split);
  out.set_seed(rec.seed);
  PlanAnnotator(rec.annotator, &plan);
  const bool copied_labels = !rec.annotator || rec.annotator->labelled_frames == "first_frame_of_window";
  plan.concepts = rec.concepts;
  for (const recording::RecordedWindow& w : rec.windows) {
    auto* st = out.add_steps();
    st->set_index(w.step);
    st->set_skill(w.skill);
    st->set_num_frames(w.num_frames);
    for (int f = 0; f < w.num_frames; ++f) {
      ASSIGN_OR_RETURN(PlannedFrame pf, PlanFrame(dir, source, rec, w, f));
      pf.labels_copied = copied_labels && f != 0;
      plan.frames.push_back(std::move(pf));
    }
  }
  out.set_provenance(ProvenanceJson(rec, dir.string()));
  return plan;
}

std::string DeriveEpisodeId(const std::filesystem::path& dir, const std::string& task) {
  std::string base = dir.filename().string();
  if (base.empty()) base = dir.parent_path().filename().string();  // "dir/" has an empty filename
  if (base.rfind(task, 0) == 0) return base;
  return absl::StrCat(task, "-", base);
}

}  // namespace

absl::StatusOr<recording::TaskVocabulary> Store::StoredVocabulary(const std::string& task) {
  auto missing = [&](const char* what) {
    return absl::FailedPreconditionError(absl::StrCat("the store has no ", what, " for task '", task,
                                                      "': store the task first (ctree store init-task --task ", task,
                                                      ", or PutConceptSet and PutSkillLibrary)"));
  };
  absl::StatusOr<v1::ConceptSet> set = GetConceptSet(task, 0);
  if (absl::IsNotFound(set.status())) return missing("concept set");
  RETURN_IF_ERROR(set.status());
  absl::StatusOr<v1::SkillLibrary> library = GetSkillLibrary(task);
  if (absl::IsNotFound(library.status())) return missing("skill library");
  RETURN_IF_ERROR(library.status());
  recording::TaskVocabulary vocabulary;
  for (const v1::Concept& c : set->concepts()) vocabulary.concepts.push_back(c.name());
  for (const v1::Skill& s : library->skills()) vocabulary.skills.push_back(s.name());
  return vocabulary;
}

absl::StatusOr<v1::Episode> Store::ImportEpisodeDir(const std::string& path, const std::string& episode_id,
                                                    const std::string& robot_id) {
  if (path.empty()) return absl::InvalidArgumentError("import path is empty");
  const std::filesystem::path dir(path);
  ASSIGN_OR_RETURN(ImportPlan plan, ReadPlan(dir, [this](const std::string& task) { return StoredVocabulary(task); }));
  v1::Episode& ep = plan.episode;
  ep.set_episode_id(episode_id.empty() ? DeriveEpisodeId(dir, ep.task()) : episode_id);
  ep.set_robot_id(robot_id);
  RETURN_IF_ERROR(ValidateEpisode(ep));

  absl::MutexLock lock(&mu_);
  Transaction txn(db_.get());
  RETURN_IF_ERROR(txn.Begin());
  NewFileSet new_files;
  RETURN_IF_ERROR(InsertEpisodeRows(ep));
  const int64_t now = NowNs();
  for (size_t i = 0; i < plan.frames.size(); ++i) {
    PlannedFrame& pf = plan.frames[i];
    v1::Frame& f = pf.meta;
    absl::StatusOr<std::string> bytes = util::ReadFile(pf.file);
    if (!bytes.ok())
      return absl::NotFoundError(absl::StrCat("episode directory '", path, "': frame ", f.sequence(), ": cannot read '",
                                              pf.file, "': ", bytes.status().message()));
    f.set_image(*std::move(bytes));
    f.set_episode_id(ep.episode_id());
    f.set_robot_id(robot_id);
    if (absl::Status s = ValidateFrame(f); !s.ok())
      return absl::InvalidArgumentError(absl::StrCat("'", pf.file, "': ", s.message()));
    if (int w = 0, h = 0; f.encoding() == v1::IMAGE_ENCODING_PNG && PngSize(f.image(), &w, &h) &&
                          (w != f.width() || h != f.height()))
      return absl::InvalidArgumentError(absl::StrCat("'", pf.file, "': image is ", w, "x", h,
                                                     ", episode.json declares ", f.width(), "x", f.height()));
    ASSIGN_OR_RETURN(int64_t frame_id, InsertFrame(f, &new_files));
    f.clear_image();
    auto put = [&](const std::vector<uint8_t>& values, const std::string& annotator, const std::string& model,
                   bool copied) -> absl::Status {
      for (size_t k = 0; k < values.size() && k < plan.concepts.size(); ++k) {
        v1::Label l;
        l.set_frame_id(frame_id);
        l.set_concept_name(plan.concepts[k]);
        l.set_value(values[k]);
        l.set_annotator(annotator);
        l.set_model(model);
        l.set_copied_from_window_start(copied);
        RETURN_IF_ERROR(UpsertLabel(l, now));
      }
      return absl::OkStatus();
    };
    RETURN_IF_ERROR(put(pf.labels, plan.annotator, plan.annotator_model, pf.labels_copied));
    RETURN_IF_ERROR(put(pf.truth, kTruthAnnotator, "simulator", false));
  }
  ASSIGN_OR_RETURN(v1::Episode out, ReadEpisode(ep.episode_id()));
  RETURN_IF_ERROR(txn.Commit());
  new_files.Keep();
  return out;
}

}  // namespace concepttree::store
