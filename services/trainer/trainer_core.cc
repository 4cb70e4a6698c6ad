#include <cmath>
#include "services/trainer/trainer_core.h"

#include <algorithm>
#include <chrono>
#include <set>

#include "absl/strings/str_cat.h"
#include "common/encoder/encoder.h"
#include "common/pipeline/concept_tree.h"
#include "common/pipeline/encoder_record.h"
#include "common/pipeline/frames.h"
#include "common/pipeline/training_data.h"
#include "common/util/status_macros.h"
#include "common/util/uuid.h"

namespace concepttree::services {
namespace {

double Now() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

bool Terminal(v1::JobState s) {
  return s == v1::JOB_STATE_SUCCEEDED || s == v1::JOB_STATE_FAILED || s == v1::JOB_STATE_CANCELED;
}

}  // namespace

// One stored episode and its frames (with images).
struct TrainerEngine::LoadedEpisode {
  v1::Episode info;
  std::vector<v1::Frame> frames;
};

TrainerEngine::TrainerEngine(TrainerBackend backend) : backend_(std::move(backend)) {
  worker_ = std::thread([this] { Worker(); });
}

TrainerEngine::~TrainerEngine() { Stop(); }

void TrainerEngine::Stop() {
  {
    std::lock_guard<std::mutex> lock(mu_);
    if (stop_) return;
    stop_ = true;
    for (auto& [id, j] : jobs_) j->cancel = true;
  }
  cv_.notify_all();
  if (worker_.joinable()) worker_.join();
}

absl::StatusOr<v1::TrainingJob> TrainerEngine::Start(const v1::StartTrainingRequest& in) {
  if (in.task().empty()) return absl::InvalidArgumentError("task is required");
  v1::StartTrainingRequest req = in;
  // Unset λ and depth come from the task's skill library when the job runs (ResolveTaskDefaults).
  if (req.has_skill_loss_weight() && !(req.skill_loss_weight() >= 0 && std::isfinite(req.skill_loss_weight())))
    return absl::InvalidArgumentError(
        absl::StrCat("skill_loss_weight must be a finite number >= 0, got ", req.skill_loss_weight()));
  if (req.has_max_depth() && req.max_depth() < 1)
    return absl::InvalidArgumentError(absl::StrCat(
        "max_depth must be >= 1, got ", req.max_depth(), " (leave it unset for the task's default)"));
  if (req.encoder() == v1::ENCODER_KIND_UNSPECIFIED) req.set_encoder(v1::ENCODER_KIND_CLASSIC);
  if (!v1::EncoderKind_IsValid(req.encoder()))
    return absl::InvalidArgumentError(
        absl::StrCat("unknown encoder ", req.encoder(), " (ENCODER_KIND_CLASSIC or ENCODER_KIND_ONNX)"));
  if (req.encoder() == v1::ENCODER_KIND_ONNX && req.onnx_model_path().empty())
    return absl::InvalidArgumentError("encoder ENCODER_KIND_ONNX needs onnx_model_path");
  const bool onnx_sides = req.onnx_input_size() != 0 || req.onnx_extra_input_sizes_size() > 0;
  if (onnx_sides && req.encoder() != v1::ENCODER_KIND_ONNX)
    return absl::InvalidArgumentError("onnx_input_size and onnx_extra_input_sizes are for encoder ENCODER_KIND_ONNX");
  // An old client's string encoder (field 7) arrives as an unknown field: refuse rather than
  // train the classic encoder beside a model path it was never meant to ignore.
  if (req.encoder() != v1::ENCODER_KIND_ONNX &&
      (!req.onnx_model_path().empty() || !req.onnx_output_layer().empty() || !req.onnx_pooling().empty()))
    return absl::InvalidArgumentError(
        "onnx_model_path, onnx_output_layer and onnx_pooling are for encoder ENCODER_KIND_ONNX; the encoder is "
        "unset or classic");
  if (req.onnx_input_size() != 0 && (req.onnx_input_size() < 8 || req.onnx_input_size() > 4096))
    return absl::InvalidArgumentError(
        absl::StrCat("onnx_input_size must be 0 (the default) or in [8, 4096], got ", req.onnx_input_size()));
  for (const int side : req.onnx_extra_input_sizes())
    if (side < 8 || side > 4096)
      return absl::InvalidArgumentError(absl::StrCat("onnx_extra_input_sizes must each be in [8, 4096], got ", side));
  if (req.steps() < 0) return absl::InvalidArgumentError("steps must be >= 0");
  if (!(req.weight_decay() >= 0) || !std::isfinite(req.weight_decay()))
    return absl::InvalidArgumentError(absl::StrCat("weight_decay must be a finite number >= 0, got ", req.weight_decay()));
  if (!(req.label_smoothing() >= 0 && req.label_smoothing() < 0.5))
    return absl::InvalidArgumentError(absl::StrCat("label_smoothing must be in [0, 0.5), got ", req.label_smoothing()));
  if (req.steps() == 0) req.set_steps(1000);
  if (req.annotator().empty()) req.set_annotator("sim-vlm");
  if (req.validation_fraction() < 0 || req.validation_fraction() >= 1)
    return absl::InvalidArgumentError("validation_fraction must be in [0, 1)");
  auto job = std::make_shared<Job>();
  job->state.set_job_id(util::NewUuid());
  job->state.set_state(v1::JOB_STATE_QUEUED);
  job->state.set_stage(v1::TRAINING_STAGE_QUEUED);
  *job->state.mutable_request() = req;
  v1::TrainingJob started;  // copied under the lock: the worker may already be updating it
  {
    std::lock_guard<std::mutex> lock(mu_);
    if (stop_) return absl::UnavailableError("trainer is shutting down");
    if (queue_.size() >= kMaxQueuedJobs)
      return absl::ResourceExhaustedError(absl::StrCat(queue_.size(), " training jobs are already queued (at most ",
                                                       kMaxQueuedJobs, "); wait for one to end or cancel one"));
    ForgetEndedJobsLocked();
    jobs_[job->state.job_id()] = job;
    job_order_.push_back(job->state.job_id());
    queue_.push_back(job);
    started = job->state;
  }
  cv_.notify_all();
  return started;
}

void TrainerEngine::ForgetEndedJobsLocked() {
  for (auto it = job_order_.begin(); jobs_.size() >= kMaxKeptJobs && it != job_order_.end();) {
    auto job = jobs_.find(*it);
    if (job == jobs_.end()) {
      it = job_order_.erase(it);
    } else if (Terminal(job->second->state.state())) {
      jobs_.erase(job);
      it = job_order_.erase(it);
    } else {
      ++it;
    }
  }
}

absl::StatusOr<v1::TrainingJob> TrainerEngine::Get(const std::string& id) {
  std::lock_guard<std::mutex> lock(mu_);
  auto it = jobs_.find(id);
  if (it == jobs_.end()) return absl::NotFoundError(absl::StrCat("no training job '", id, "'"));
  return it->second->state;
}

absl::StatusOr<v1::TrainingJob> TrainerEngine::Cancel(const std::string& id) {
  std::lock_guard<std::mutex> lock(mu_);
  auto it = jobs_.find(id);
  if (it == jobs_.end()) return absl::NotFoundError(absl::StrCat("no training job '", id, "'"));
  auto& j = it->second;
  if (Terminal(j->state.state()))
    return absl::FailedPreconditionError(absl::StrCat("job '", id, "' already ended (", v1::JobState_Name(j->state.state()), ")"));
  j->cancel = true;
  if (j->state.state() == v1::JOB_STATE_QUEUED) {
    j->state.set_state(v1::JOB_STATE_CANCELED);
    j->state.set_stage(v1::TRAINING_STAGE_FINISHED);
    ++j->version;
    queue_.erase(std::remove(queue_.begin(), queue_.end(), j), queue_.end());
    cv_.notify_all();
  }
  return j->state;
}

absl::Status TrainerEngine::Watch(const std::string& id, const std::function<bool(const v1::TrainingJob&)>& on_update,
                                  const std::function<bool()>& is_cancelled) {
  std::shared_ptr<Job> job;
  {
    std::lock_guard<std::mutex> lock(mu_);
    auto it = jobs_.find(id);
    if (it == jobs_.end()) return absl::NotFoundError(absl::StrCat("no training job '", id, "'"));
    job = it->second;
  }
  int64_t seen = -1;
  while (true) {
    v1::TrainingJob snapshot;
    {
      std::unique_lock<std::mutex> lock(mu_);
      cv_.wait_for(lock, std::chrono::milliseconds(200), [&] { return job->version != seen || stop_; });
      if (job->version == seen) {
        if (stop_) return absl::UnavailableError("trainer is shutting down");
        if (is_cancelled && is_cancelled()) return absl::CancelledError("watcher left");
        continue;
      }
      seen = job->version;
      snapshot = job->state;
    }
    if (!on_update(snapshot)) return absl::OkStatus();
    if (Terminal(snapshot.state())) return absl::OkStatus();
    if (is_cancelled && is_cancelled()) return absl::CancelledError("watcher left");
  }
}

void TrainerEngine::Update(Job* job, const std::function<void(v1::TrainingJob*)>& fn) {
  {
    std::lock_guard<std::mutex> lock(mu_);
    fn(&job->state);
    ++job->version;
  }
  cv_.notify_all();
}

void TrainerEngine::Worker() {
  while (true) {
    std::shared_ptr<Job> job;
    {
      std::unique_lock<std::mutex> lock(mu_);
      cv_.wait(lock, [&] { return stop_ || !queue_.empty(); });
      if (stop_) return;
      job = queue_.front();
      queue_.pop_front();
    }
    Update(job.get(), [](v1::TrainingJob* s) {
      s->set_state(v1::JOB_STATE_RUNNING);
      s->set_stage(v1::TRAINING_STAGE_LOADING);
    });
    const absl::Status st = Run(job.get());
    Update(job.get(), [&](v1::TrainingJob* s) {
      if (st.ok()) {
        s->set_state(v1::JOB_STATE_SUCCEEDED);
        s->set_stage(v1::TRAINING_STAGE_FINISHED);
      } else if (st.code() == absl::StatusCode::kCancelled || job->cancel) {
        s->set_state(v1::JOB_STATE_CANCELED);
        s->set_stage(v1::TRAINING_STAGE_FINISHED);
      } else {
        s->set_state(v1::JOB_STATE_FAILED);
        s->set_stage(v1::TRAINING_STAGE_FINISHED);
        s->set_error(std::string(st.message()));
      }
      s->set_eta_s(0);
    });
  }
}

absl::StatusOr<v1::StartTrainingRequest> TrainerEngine::ResolveTaskDefaults(v1::StartTrainingRequest req) const {
  if (req.has_skill_loss_weight() && req.has_max_depth()) return req;
  v1::TrainingDefaults defaults;
  absl::StatusOr<v1::SkillLibrary> lib = backend_.get_skill_library(req.task());
  if (lib.ok()) {
    defaults = lib->training_defaults();
  } else if (lib.status().code() != absl::StatusCode::kNotFound) {
    return lib.status();
  }
  if (!req.has_skill_loss_weight())
    req.set_skill_loss_weight(defaults.has_skill_loss_weight() ? defaults.skill_loss_weight() : 0.1);
  if (!req.has_max_depth()) req.set_max_depth(defaults.has_max_depth() ? defaults.max_depth() : 7);
  return req;
}

void TrainerEngine::StartStage(Job* job, v1::TrainingStage stage, int64_t total) {
  job->stage_start = Now();
  Update(job, [&](v1::TrainingJob* s) {
    s->set_stage(stage);
    s->set_step(0);
    s->set_total_steps(total);
  });
}

absl::StatusOr<std::vector<v1::Episode>> TrainerEngine::EpisodesToTrainOn(const v1::StartTrainingRequest& req) const {
  std::vector<v1::Episode> episodes;
  if (req.episode_ids_size() > 0) {
    for (const auto& id : req.episode_ids()) {
      ASSIGN_OR_RETURN(v1::Episode e, backend_.get_episode(id));
      if (e.task() != req.task())
        return absl::InvalidArgumentError(absl::StrCat("episode '", id, "' belongs to task '", e.task(), "', not '",
                                                       req.task(), "'"));
      episodes.push_back(std::move(e));
    }
  } else {
    ASSIGN_OR_RETURN(episodes, backend_.list_episodes(req.task(), "train"));
  }
  if (episodes.empty())
    return absl::FailedPreconditionError(absl::StrCat("no training episodes of task '", req.task(), "' in the store"));
  return episodes;
}

absl::StatusOr<std::vector<TrainerEngine::LoadedEpisode>> TrainerEngine::LoadEpisodes(
    Job* job, const v1::StartTrainingRequest& req, const std::vector<std::string>& names,
    pipeline::FrameLabels* labels) {
  ASSIGN_OR_RETURN(const std::vector<v1::Episode> episodes, EpisodesToTrainOn(req));
  StartStage(job, v1::TRAINING_STAGE_LOADING, static_cast<int64_t>(episodes.size()));
  std::vector<LoadedEpisode> loaded;
  for (size_t i = 0; i < episodes.size(); ++i) {
    if (job->cancel) return absl::CancelledError("training job canceled");
    LoadedEpisode le;
    le.info = episodes[i];
    ASSIGN_OR_RETURN(le.frames, backend_.list_frames(episodes[i].episode_id()));
    ASSIGN_OR_RETURN(const std::vector<v1::Label> ls, backend_.list_labels(episodes[i].episode_id(), req.annotator()));
    pipeline::AddLabels(ls, names, labels);
    loaded.push_back(std::move(le));
    Update(job, [&](v1::TrainingJob* s) { s->set_step(static_cast<int64_t>(i + 1)); });
  }
  return loaded;
}

absl::StatusOr<pipeline::FrameFeatures> TrainerEngine::EncodeFrames(Job* job, const encoder::Encoder& enc,
                                                                    const std::vector<LoadedEpisode>& loaded) {
  int64_t total_frames = 0;
  for (const auto& le : loaded) total_frames += static_cast<int64_t>(le.frames.size());
  StartStage(job, v1::TRAINING_STAGE_ENCODING, total_frames);
  pipeline::FrameFeatures features;
  int64_t cached = 0, encoded = 0, done = 0;
  for (const auto& le : loaded) {
    if (job->cancel) return absl::CancelledError("training job canceled");
    v1::GetFeaturesRequest gq;
    gq.set_encoder_id(enc.id());
    gq.set_encoder_version(enc.version());
    for (const auto& f : le.frames) gq.add_frame_ids(f.frame_id());
    ASSIGN_OR_RETURN(v1::GetFeaturesResponse got, backend_.get_features(gq));
    for (const auto& ff : got.features()) {
      // A cached vector of another dimension (a store written by another build) is encoded again.
      if (ff.values_size() != enc.dim()) continue;
      features[ff.frame_id()] = std::vector<float>(ff.values().begin(), ff.values().end());
      ++cached;
    }
    v1::PutFeaturesRequest pq;
    pq.set_encoder_id(enc.id());
    pq.set_encoder_version(enc.version());
    for (const auto& f : le.frames) {
      if (features.count(f.frame_id())) continue;
      if (job->cancel) return absl::CancelledError("training job canceled");
      ASSIGN_OR_RETURN(pipeline::PreparedFrame pf, pipeline::PrepareFrame(f));
      ASSIGN_OR_RETURN(encoder::FeatureVector h, enc.Encode(pf.image));
      auto* ff = pq.add_features();
      ff->set_frame_id(f.frame_id());
      ff->mutable_values()->Add(h.values.begin(), h.values.end());
      features[f.frame_id()] = std::move(h.values);
      ++encoded;
    }
    if (pq.features_size() > 0) RETURN_IF_ERROR(backend_.put_features(pq));
    done += static_cast<int64_t>(le.frames.size());
    const double el = Now() - job->stage_start;
    Update(job, [&](v1::TrainingJob* s) {
      s->set_step(done);
      s->set_cached_features(cached);
      s->set_encoded_features(encoded);
      s->set_eta_s(done > 0 ? el / done * (total_frames - done) : 0);
    });
  }
  return features;
}

namespace {

// The encoder factory's kind name ("classic", "onnx") of a validated request's encoder.
std::string EncoderKindName(v1::EncoderKind kind) { return kind == v1::ENCODER_KIND_ONNX ? "onnx" : "classic"; }

absl::StatusOr<encoder::EncoderSpec> EncoderSpecOf(const v1::StartTrainingRequest& req) {
  encoder::EncoderSpec spec;
  spec.kind = EncoderKindName(req.encoder());
  spec.model_path = req.onnx_model_path();
  spec.output_layer = req.onnx_output_layer();
  spec.input_size = req.onnx_input_size();
  spec.extra_input_sizes.assign(req.onnx_extra_input_sizes().begin(), req.onnx_extra_input_sizes().end());
  if (!req.onnx_pooling().empty()) {
    ASSIGN_OR_RETURN(spec.pooling, encoder::ParsePooling(req.onnx_pooling()));
  }
  return spec;
}

pipeline::TrainOptions TrainOptionsOf(const v1::StartTrainingRequest& req) {
  pipeline::TrainOptions opt;
  opt.lambda = req.skill_loss_weight();
  opt.steps = req.steps();
  opt.weight_decay = req.has_weight_decay() ? req.weight_decay() : pipeline::DefaultWeightDecay(EncoderKindName(req.encoder()));
  opt.label_smoothing = req.label_smoothing();
  opt.history = req.history();
  opt.tree.max_depth = req.max_depth();
  opt.held_out_decision_concepts = req.decision_concepts() == v1::DECISION_CONCEPTS_HELD_OUT ||
                                   req.decision_concepts() == v1::DECISION_CONCEPTS_CHOOSE;
  opt.choose_decision_concepts = req.decision_concepts() == v1::DECISION_CONCEPTS_CHOOSE;
  opt.seed = req.seed();
  return opt;
}

}  // namespace

absl::Status TrainerEngine::Run(Job* job) {
  // Loading: the task's training defaults, episodes, concept set, frames and labels.
  ASSIGN_OR_RETURN(const v1::StartTrainingRequest req, ResolveTaskDefaults(job->state.request()));
  Update(job, [&](v1::TrainingJob* s) { *s->mutable_request() = req; });
  ASSIGN_OR_RETURN(const v1::ConceptSet cs, backend_.get_concept_set(req.task()));
  std::vector<std::string> names;
  for (const auto& c : cs.concepts()) names.push_back(c.name());
  if (names.empty()) return absl::FailedPreconditionError(absl::StrCat("task '", req.task(), "' has an empty concept set"));
  pipeline::FrameLabels labels;
  ASSIGN_OR_RETURN(const std::vector<LoadedEpisode> loaded, LoadEpisodes(job, req, names, &labels));

  // Encoding, with the store's feature cache.
  ASSIGN_OR_RETURN(const encoder::EncoderSpec spec, EncoderSpecOf(req));
  ASSIGN_OR_RETURN(const std::unique_ptr<encoder::Encoder> enc, encoder::CreateEncoder(spec));
  ASSIGN_OR_RETURN(const pipeline::FrameFeatures features, EncodeFrames(job, *enc, loaded));

  // Episodes -> windows of features and labels; the last episodes are the validation split.
  std::vector<pipeline::EpisodeData> train, val;
  const size_t n_val = pipeline::ValidationEpisodeCount(loaded.size(), req.validation_fraction());
  for (size_t i = 0; i < loaded.size(); ++i) {
    ASSIGN_OR_RETURN(pipeline::EpisodeData ed, pipeline::AssembleEpisode(loaded[i].info, loaded[i].frames, features,
                                                                         labels, names, enc->dim(), req.annotator()));
    (i + n_val >= loaded.size() ? val : train).push_back(std::move(ed));
  }

  // Concept layer + tree.
  StartStage(job, v1::TRAINING_STAGE_CONCEPT_LAYER, req.steps());
  pipeline::TrainOptions opt = TrainOptionsOf(req);
  opt.cancel = &job->cancel;
  opt.on_progress = [&](const pipeline::TrainStage& ts) {
    if (ts.stage == "concept_layer") {
      const double el = Now() - job->stage_start;
      Update(job, [&](v1::TrainingJob* s) {
        s->set_step(ts.step);
        s->set_loss(ts.loss);
        s->set_eta_s(ts.step > 0 ? el / ts.step * (ts.total_steps - ts.step) : 0);
      });
    } else if (ts.stage == "tree" && ts.step == 0) {
      StartStage(job, v1::TRAINING_STAGE_TREE, 1);
    }
  };
  ASSIGN_OR_RETURN(v1::ModelFile mf,
                   pipeline::TrainConceptTree(train, names, req.task(), pipeline::DescribeEncoder(*enc, spec), opt));
  mf.mutable_concept_set()->set_version(cs.version());
  if (job->cancel) return absl::CancelledError("training job canceled");

  // Validation on the held-out episodes' decision frames.
  StartStage(job, v1::TRAINING_STAGE_VALIDATING, static_cast<int64_t>(val.size()));
  std::map<std::string, double> metrics;
  if (!val.empty()) {
    ASSIGN_OR_RETURN(const pipeline::ConceptTreePolicy pol, pipeline::ConceptTreePolicy::Load(mf));
    ASSIGN_OR_RETURN(const pipeline::DecisionFrameScore score, pipeline::ScoreOnDecisionFrames(pol, val));
    metrics["val_completion_rate"] = score.completion_rate;
    metrics["val_step_accuracy"] = score.step_accuracy;
    metrics["val_episodes"] = score.episodes;
  }
  metrics["train_episodes"] = static_cast<double>(train.size());
  metrics["tree_nodes"] = mf.tree().feature_size();
  for (const auto& [k, v] : metrics) (*mf.mutable_training()->mutable_metrics())[k] = v;
  return Register(job, req, mf, metrics);
}

absl::Status TrainerEngine::Register(Job* job, const v1::StartTrainingRequest& req, const v1::ModelFile& mf,
                                     const std::map<std::string, double>& metrics) {
  StartStage(job, v1::TRAINING_STAGE_REGISTERING, 1);
  v1::PutModelRequest pm;
  pm.mutable_info()->set_task(req.task());
  pm.mutable_info()->set_job_id(job->state.job_id());
  for (const auto& [k, v] : metrics) (*pm.mutable_info()->mutable_metrics())[k] = v;
  *pm.mutable_model() = mf;
  pm.set_activate(false);
  ASSIGN_OR_RETURN(v1::ModelInfo info, backend_.put_model(pm));
  if (req.activate()) RETURN_IF_ERROR(backend_.activate(info.model_version()).status());
  Update(job, [&](v1::TrainingJob* s) {
    s->set_model_version(info.model_version());
    for (const auto& [k, v] : metrics) (*s->mutable_metrics())[k] = v;
  });
  return absl::OkStatus();
}

}  // namespace concepttree::services
