// Store::ImportEpisodeDir: an episode directory (docs/EPISODE_FORMAT.md, read with ct_sim's
// ReadEpisodeDir) → one transaction of rows and content-addressed image files.
//
// Two stages. Reading (no lock held) validates the whole directory with the simulator's
// reader — format and version, task, skills, concepts, windows tiling the frames, label
// vectors, every frame file present — and lays out the rows, so most errors cost nothing.
// Writing (store mutex held, one transaction) reads each frame file's bytes (not decoded,
// stored as they are), stores them content-addressed and inserts the rows; anything failing
// there rolls back and removes the image files this import created.
#include <cctype>
#include <filesystem>
#include <vector>

#include "absl/strings/str_cat.h"
#include "common/sim/episode.h"
#include "common/sim/episode_io.h"
#include "common/sim/task.h"
#include "common/sim/task_proto.h"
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
  v1::SkillLibrary library;           // the task's library (stored when the task has none)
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

std::string ProvenanceJson(const sim::Episode& ep, const std::string& path) {
  nlohmann::ordered_json j;
  j["source"] = ep.provenance.source;
  j["generator"] = ep.provenance.generator;
  j["generator_version"] = ep.provenance.generator_version;
  if (!ep.provenance.note.empty()) j["note"] = ep.provenance.note;
  j["imported_from"] = path;
  j["image_storage"] = std::string(sim::FrameStorageName(ep.storage));
  if (!ep.final_state.empty()) j["goal_reached"] = ep.goal_reached;
  return j.dump();
}

// Frame `f` of window `w`: its file (named in episode.json's frames[], which must stay
// inside `dir`), its metadata and its label vectors. `source` is episode.json's path.
absl::StatusOr<PlannedFrame> PlanFrame(const std::filesystem::path& dir, const std::string& source,
                                       const nlohmann::json& files, const sim::Episode& ep, const sim::SkillWindow& w,
                                       int f) {
  const int index = w.first_frame + f;
  if (index < 0 || static_cast<size_t>(index) >= files.size() || !files[index].contains("file") ||
      !files[index]["file"].is_string())
    return absl::InvalidArgumentError(absl::StrCat(source, ": frames[", index, "]: no file name"));
  const std::string rel = files[index]["file"].get<std::string>();
  const std::filesystem::path relp = std::filesystem::path(rel).lexically_normal();
  if (relp.is_absolute() || relp.empty() || *relp.begin() == "..")
    return absl::InvalidArgumentError(absl::StrCat(source, ": frames[", index, "]: file '", rel,
                                                   "' must be a path inside the episode directory"));
  PlannedFrame pf;
  pf.file = (dir / relp).string();
  v1::Frame& m = pf.meta;
  m.set_encoding(EncodingFromFileName(rel));
  if (m.encoding() == v1::IMAGE_ENCODING_UNSPECIFIED)
    return absl::InvalidArgumentError(
        absl::StrCat(source, ": frames[", index, "]: file '", rel, "' is neither .png nor .jpg"));
  m.set_camera_id("side");
  m.set_sequence(index);
  m.set_step(w.step);
  m.set_window_index(f);
  m.set_width(ep.frame_width);
  m.set_height(ep.frame_height);
  if (ep.storage == sim::FrameStorage::kCropped) {  // full camera frames are not cropped yet
    m.mutable_crop()->set_x(ep.crop.x);
    m.mutable_crop()->set_y(ep.crop.y);
    m.mutable_crop()->set_side(ep.crop.side);
    m.mutable_crop()->set_output_size(ep.frame_width);
  }
  if (static_cast<size_t>(f) < w.labels.size()) pf.labels = w.labels[f];
  if (static_cast<size_t>(f) < w.truth.size()) pf.truth = w.truth[f].value;
  return pf;
}

// Reads and validates the directory with the simulator's reader (ct_sim: format, version,
// task, skills, concepts, windows tiling the frames, label vectors, every frame file
// present), then lays out the rows to write. Frame images are not decoded: the store keeps
// the files' bytes as they are.
absl::StatusOr<ImportPlan> ReadPlan(const std::filesystem::path& dir) {
  sim::EpisodeReadOptions read;
  read.load_frames = false;
  ASSIGN_OR_RETURN(sim::Episode ep, sim::ReadEpisodeDir(dir.string(), read));
  const std::string source = (dir / "episode.json").string();
  if (ep.storage == sim::FrameStorage::kNone)
    return absl::InvalidArgumentError(absl::StrCat(
        source, ": image.storage is \"none\"; the store imports episodes with their frames (labels hang on frames)"));

  // ReadEpisodeDir has validated the JSON; read it once more for the frame file names.
  ASSIGN_OR_RETURN(std::string text, util::ReadFile(source));
  const nlohmann::json j = nlohmann::json::parse(text, nullptr, /*allow_exceptions=*/false);
  if (j.is_discarded() || !j.contains("frames") || !j["frames"].is_array())
    return absl::InvalidArgumentError(absl::StrCat(source, ": changed while it was being read"));
  const nlohmann::json& files = j["frames"];

  ImportPlan plan;
  v1::Episode& out = plan.episode;
  out.set_task(ep.task);
  out.set_split(std::string(sim::SplitName(ep.split)));
  out.set_seed(ep.seed);
  if (ep.annotator && ep.annotator->kind == "simulated") {
    plan.annotator = kSimulatedVlmAnnotator;
    plan.annotator_model = ep.annotator->id;
  } else if (ep.annotator) {
    plan.annotator = ep.annotator->id;         // e.g. "openai"
    plan.annotator_model = ep.annotator->kind;  // e.g. "gpt-5.1"
  } else {
    plan.annotator = "unknown-annotator";
  }
  const bool copied_labels = !ep.annotator || ep.annotator->labelled_frames == "first_frame_of_window";
  plan.concepts = ep.concepts;
  for (const sim::SkillWindow& w : ep.windows) {
    auto* st = out.add_steps();
    st->set_index(w.step);
    st->set_skill(w.skill);
    st->set_num_frames(w.num_frames());
    for (int f = 0; f < w.num_frames(); ++f) {
      ASSIGN_OR_RETURN(PlannedFrame pf, PlanFrame(dir, source, files, ep, w, f));
      pf.labels_copied = copied_labels && f != 0;
      plan.frames.push_back(std::move(pf));
    }
  }
  out.set_provenance(ProvenanceJson(ep, dir.string()));

  // The task's library, for a store that has none yet.
  const sim::TaskSpec& spec = ep.spec();
  plan.library = sim::SkillLibraryProto(spec);
  return plan;
}

std::string DeriveEpisodeId(const std::filesystem::path& dir, const std::string& task) {
  std::string base = dir.filename().string();
  if (base.empty()) base = dir.parent_path().filename().string();  // "dir/" has an empty filename
  if (base.rfind(task, 0) == 0) return base;
  return absl::StrCat(task, "-", base);
}

}  // namespace

absl::StatusOr<v1::Episode> Store::ImportEpisodeDir(const std::string& path, const std::string& episode_id,
                                                    const std::string& robot_id) {
  if (path.empty()) return absl::InvalidArgumentError("import path is empty");
  const std::filesystem::path dir(path);
  ASSIGN_OR_RETURN(ImportPlan plan, ReadPlan(dir));
  v1::Episode& ep = plan.episode;
  ep.set_episode_id(episode_id.empty() ? DeriveEpisodeId(dir, ep.task()) : episode_id);
  ep.set_robot_id(robot_id);
  RETURN_IF_ERROR(ValidateEpisode(ep));

  absl::MutexLock lock(&mu_);
  Transaction txn(db_.get());
  RETURN_IF_ERROR(txn.Begin());
  NewFileSet new_files;
  RETURN_IF_ERROR(InsertEpisodeRows(ep));
  // A store that knows nothing of the task yet gets the episode's concept set (frozen: it
  // is the reviewed set the simulator labels with) and the task's skill library.
  {
    ASSIGN_OR_RETURN(bool has_set, internal::Exists(*db_, "SELECT 1 FROM concept_sets WHERE task = ?", ep.task()));
    if (!has_set) {
      v1::ConceptSet set;
      set.set_task(ep.task());
      set.set_version(1);
      set.set_frozen(true);
      for (const std::string& c : plan.concepts) set.add_concepts()->set_name(c);
      RETURN_IF_ERROR(InsertConceptSetRows(set));
    }
    ASSIGN_OR_RETURN(bool has_lib, internal::Exists(*db_, "SELECT 1 FROM skill_libraries WHERE task = ?", ep.task()));
    if (!has_lib) RETURN_IF_ERROR(UpsertSkillLibrary(plan.library));
  }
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
