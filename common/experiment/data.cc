#include "common/experiment/data.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <map>
#include <memory>
#include <mutex>
#include <thread>

#include "absl/strings/str_cat.h"
#include "common/experiment/feature_cache.h"
#include "common/sim/episode.h"
#include "common/util/status_macros.h"

namespace concepttree::experiment {
namespace {

using Clock = std::chrono::steady_clock;

double Seconds(Clock::time_point a, Clock::time_point b) { return std::chrono::duration<double>(b - a).count(); }

// One frame to draw and encode: the pose, its frame key and where the feature goes.
struct FrameJob {
  sim::ScenePose pose;
  uint64_t key = 0;
  int row = 0;
  bool augment = false;  // jitter the frame (DataOptions::augment) with augment_seed
  uint64_t augment_seed = 0;
};

// Renders and encodes `jobs` of one kitchen into rows of `out`, on `threads` workers.
absl::Status EncodeJobs(const sim::Kitchen& kitchen, const encoder::Encoder& enc, const std::vector<FrameJob>& jobs,
                        int threads, const image::AugmentOptions& augment, FeatureCache* cache, Eigen::MatrixXd* out,
                        double* render_s, double* encode_s, std::vector<cv::Mat>* images = nullptr) {
  std::atomic<size_t> next{0};
  std::mutex mu;
  absl::Status first_error;
  double r_total = 0, e_total = 0;
  auto work = [&]() {
    double r = 0, e = 0;
    for (size_t i = next++; i < jobs.size(); i = next++) {
      const auto t0 = Clock::now();
      absl::StatusOr<cv::Mat> img =
          sim::PreprocessSquare(kitchen.renderer().RenderCentreSquare(jobs[i].pose, jobs[i].key));
      if (img.ok() && jobs[i].augment) img = image::Augment(*img, augment, jobs[i].augment_seed);
      const auto t1 = Clock::now();
      r += Seconds(t0, t1);
      absl::StatusOr<encoder::FeatureVector> h = absl::UnknownError("not encoded");
      if (!img.ok()) {
        h = img.status();
      } else {
        const uint64_t key = cache != nullptr ? FeatureCache::KeyOf(*img) : 0;
        encoder::FeatureVector cached;
        if (cache != nullptr && cache->Lookup(key, &cached.values)) {
          h = std::move(cached);
        } else {
          h = enc.Encode(*img);
          if (h.ok() && cache != nullptr) cache->Insert(key, h->values);
        }
      }
      e += Seconds(t1, Clock::now());
      std::lock_guard<std::mutex> lock(mu);
      if (images != nullptr && img.ok()) (*images)[static_cast<size_t>(jobs[i].row)] = *img;
      if (!h.ok()) {
        if (first_error.ok()) first_error = h.status();
        continue;
      }
      if (static_cast<int>(h->values.size()) != out->cols()) {
        if (first_error.ok())
          first_error = absl::InternalError(absl::StrCat("encoder returned ", h->values.size(), " values, expected ",
                                                         out->cols()));
        continue;
      }
      for (size_t j = 0; j < h->values.size(); ++j) (*out)(jobs[i].row, static_cast<int>(j)) = h->values[j];
    }
    std::lock_guard<std::mutex> lock(mu);
    r_total += r;
    e_total += e;
  };
  const int n = std::max(1, std::min<int>(threads, static_cast<int>(jobs.size())));
  if (n == 1) {
    work();
  } else {
    std::vector<std::thread> pool;
    for (int t = 0; t < n; ++t) pool.emplace_back(work);
    for (auto& t : pool) t.join();
  }
  *render_s += r_total;
  *encode_s += e_total;
  return first_error;
}

int TestEpisodesFor(const sim::TaskSpec& task, const DataOptions& o) {
  return o.test_episodes > 0 ? o.test_episodes : task.eval_episodes;
}

}  // namespace

Eigen::MatrixXd TaskData::TestTruth() const {
  Eigen::MatrixXd t = Eigen::MatrixXd::Zero(test_features.rows(), num_concepts());
  for (const TestEpisode& ep : test)
    for (const TestStep& st : ep.steps)
      for (int k = 0; k < num_concepts() && k < static_cast<int>(st.truth.size()); ++k) t(st.row, k) = st.truth[k];
  return t;
}

std::vector<int> KeptFrames(int length, int stride) {
  std::vector<int> f;
  for (int i = 0; i < length; i += std::max(1, stride)) f.push_back(i);
  return f;
}

int FramesToEncode(const sim::TaskSpec& task, const DataOptions& o) {
  const int per_window = static_cast<int>(KeptFrames(o.window_frames, o.frame_stride).size());
  return o.train_episodes * task.num_steps() * per_window * (1 + std::max(0, o.augment_copies)) +
         TestEpisodesFor(task, o) * task.num_steps();
}

// Long by design: the data collection in order (episodes, windows, frames, labels, features, test
// steps) with one progress count across it.
absl::StatusOr<TaskData> CollectTaskData(const sim::TaskSpec& task, const encoder::Encoder& enc,
                                         const DataOptions& o) {
  if (o.train_episodes <= 0) return absl::InvalidArgumentError("need at least one training episode");
  if (o.test_split == sim::Split::kTrain && o.test_seed_base < o.train_seed_base + o.train_episodes &&
      o.test_seed_base + static_cast<uint64_t>(std::max(1, o.test_episodes > 0 ? o.test_episodes : task.eval_episodes)) >
          o.train_seed_base)
    return absl::InvalidArgumentError("test episodes from the training split must not reuse training seeds");
  if (o.window_frames <= 0 || o.window_frames > sim::kWindowFrames)
    return absl::InvalidArgumentError(
        absl::StrCat("window frames must be in [1, ", sim::kWindowFrames, "], got ", o.window_frames));
  if (o.frame_stride <= 0 || o.frame_stride > sim::kWindowFrames)
    return absl::InvalidArgumentError(
        absl::StrCat("frame stride must be in [1, ", sim::kWindowFrames, "], got ", o.frame_stride));
  const auto t_start = Clock::now();
  std::unique_ptr<FeatureCache> cache;
  if (!o.feature_cache_dir.empty()) {
    ASSIGN_OR_RETURN(cache, FeatureCache::Open(o.feature_cache_dir, enc.version(), enc.dim()));
  }
  TaskData d;
  d.task = &task;
  d.feature_dim = enc.dim();
  d.frame_stride = o.frame_stride;
  const std::vector<int> kept = KeptFrames(o.window_frames, o.frame_stride);
  d.frames_per_window = static_cast<int>(kept.size());
  const int m = task.num_concepts();
  const int total_frames = FramesToEncode(task, o);
  int frames_done = 0;

  // Classes: the distinct skills of the expert sequence (every training episode runs it).
  d.classes = task.expert_sequence;
  std::sort(d.classes.begin(), d.classes.end());
  d.classes.erase(std::unique(d.classes.begin(), d.classes.end()), d.classes.end());
  std::map<std::string, int> class_of;
  for (size_t i = 0; i < d.classes.size(); ++i) class_of[d.classes[i]] = static_cast<int>(i);

  const int n_train = o.train_episodes * task.num_steps() * d.frames_per_window;
  d.train_features.setZero(n_train, enc.dim());
  d.train_labels.setZero(n_train, m);
  d.train_similarity.setZero(n_train, m);
  d.train_class.assign(n_train, 0);
  if (o.augment_copies < 0 || o.augment_copies > 16)
    return absl::InvalidArgumentError(absl::StrCat("augment copies must be in [0, 16], got ", o.augment_copies));
  d.train_aug_features.setZero(static_cast<Eigen::Index>(n_train) * o.augment_copies, enc.dim());
  int aug_row = 0;

  sim::EpisodeOptions no_pixels;
  no_pixels.frames = sim::FrameStorage::kNone;  // we draw only the frames we keep
  int row = 0;
  int64_t drifted = 0, window_frames = 0, wrong_labels = 0, labels_seen = 0;
  for (int e = 0; e < o.train_episodes; ++e) {
    TrainEpisodeRef ep;
    ep.sim_seed = o.train_seed_base + static_cast<uint64_t>(e);
    ASSIGN_OR_RETURN(std::unique_ptr<sim::Kitchen> kitchen,
                     sim::Kitchen::Create(task.id, sim::Split::kTrain, ep.sim_seed, no_pixels));
    for (const std::string& skill : task.expert_sequence) {
      const sim::State before = kitchen->state();
      ASSIGN_OR_RETURN(sim::SkillWindow w, kitchen->Execute(skill));
      const sim::State& after = kitchen->state();
      if (static_cast<int>(w.labels.size()) != w.length || static_cast<int>(w.similarity.size()) != w.length)
        return absl::InternalError(absl::StrCat(task.id, " episode ", ep.sim_seed, " step ", w.step,
                                                ": the simulator returned no labels or similarity scores"));
      for (const sim::ConceptTruth& tr : w.truth) drifted += tr.value != w.truth.front().value;
      window_frames += static_cast<int64_t>(w.truth.size());
      for (int k = 0; k < m; ++k) wrong_labels += w.labels.front()[k] != w.truth.front().value[k];
      labels_seen += m;
      WindowRef ref;
      ref.step = w.step;
      ref.skill = skill;
      ref.skill_class = class_of.at(skill);
      ref.row_begin = row;
      ref.rows = d.frames_per_window;
      std::vector<FrameJob> jobs;
      for (int f : kept) {
        if (f >= w.length) break;
        FrameJob j;
        j.pose = kitchen->model().WindowPose(before, skill, after, f);
        j.key = static_cast<uint64_t>(w.first_frame + f);
        j.row = row;
        jobs.push_back(std::move(j));
        for (int k = 0; k < m; ++k) {
          d.train_labels(row, k) = w.labels[f][k];
          d.train_similarity(row, k) = w.similarity[f][k];
        }
        d.train_class[row] = ref.skill_class;
        ++row;
      }
      RETURN_IF_ERROR(EncodeJobs(*kitchen, enc, jobs, o.threads, o.augment, cache.get(), &d.train_features, &d.render_seconds,
                                 &d.encode_seconds));
      frames_done += static_cast<int>(jobs.size());
      if (o.augment_copies > 0) {
        std::vector<FrameJob> aug;
        for (const FrameJob& j : jobs)
          for (int c = 0; c < o.augment_copies; ++c) {
            FrameJob a = j;
            a.augment = true;
            a.augment_seed = (ep.sim_seed * 1000003ull + static_cast<uint64_t>(j.row)) * 17ull + static_cast<uint64_t>(c);
            a.row = aug_row++;
            d.train_aug_source.push_back(j.row);
            aug.push_back(std::move(a));
          }
        RETURN_IF_ERROR(EncodeJobs(*kitchen, enc, aug, o.threads, o.augment, cache.get(), &d.train_aug_features,
                                   &d.render_seconds, &d.encode_seconds));
        frames_done += static_cast<int>(aug.size());
      }
      if (o.on_frames) o.on_frames(frames_done, total_frames);
      ep.windows.push_back(std::move(ref));
    }
    d.train.push_back(std::move(ep));
  }
  if (row != n_train) return absl::InternalError("training frame count mismatch");
  d.window_drift = window_frames > 0 ? static_cast<double>(drifted) / static_cast<double>(window_frames) : 0.0;
  d.label_error = labels_seen > 0 ? static_cast<double>(wrong_labels) / static_cast<double>(labels_seen) : 0.0;

  const int n_test_eps = TestEpisodesFor(task, o);
  d.test_features.setZero(n_test_eps * task.num_steps(), enc.dim());
  if (o.keep_test_images) d.test_images.resize(static_cast<size_t>(n_test_eps * task.num_steps()));
  sim::EpisodeOptions test_opts = no_pixels;
  test_opts.labels = false;
  test_opts.similarity = false;
  row = 0;
  for (int e = 0; e < n_test_eps; ++e) {
    TestEpisode ep;
    ep.sim_seed = o.test_seed_base + static_cast<uint64_t>(e);
    ASSIGN_OR_RETURN(std::unique_ptr<sim::Kitchen> kitchen,
                     sim::Kitchen::Create(task.id, o.test_split, ep.sim_seed, test_opts));
    std::vector<FrameJob> jobs;
    for (const std::string& skill : task.expert_sequence) {
      TestStep st;
      st.row = row;
      st.expected = skill;
      auto it = class_of.find(skill);
      st.expected_class = it == class_of.end() ? -1 : it->second;
      st.truth = kitchen->Truth().value;
      FrameJob j;
      j.pose = kitchen->model().RestPose(kitchen->state());  // frame 0 of the window to come
      j.key = static_cast<uint64_t>(kitchen->frames_done());
      j.row = row;
      jobs.push_back(std::move(j));
      ep.steps.push_back(std::move(st));
      ++row;
      // The paper's protocol: the expert skill runs whatever was predicted.
      RETURN_IF_ERROR(kitchen->Execute(skill).status());
    }
    RETURN_IF_ERROR(EncodeJobs(*kitchen, enc, jobs, o.threads, o.augment, cache.get(), &d.test_features, &d.render_seconds,
                               &d.encode_seconds, o.keep_test_images ? &d.test_images : nullptr));
    frames_done += static_cast<int>(jobs.size());
    if (o.on_frames) o.on_frames(frames_done, total_frames);
    d.test.push_back(std::move(ep));
  }
  if (cache) {
    RETURN_IF_ERROR(cache->Flush());
    d.cache_hits = cache->hits();
    d.cache_misses = cache->misses();
  }
  d.wall_seconds = Seconds(t_start, Clock::now());
  return d;
}

}  // namespace concepttree::experiment
