#include "services/labeler/labeler_core.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <deque>

#include "absl/strings/str_cat.h"
#include "common/util/sha256.h"
#include "common/util/status_macros.h"
#include "common/util/uuid.h"
#include "common/vlm/chat_client.h"
#include "common/vlm/image_labeler.h"
#include "common/vlm/label_prompt.h"
#include "services/common/timestamp.h"

namespace concepttree::services {

using Clock = std::chrono::steady_clock;

struct LabelerEngine::Job {
  v1::LabelingJob state;
  v1::VlmEndpoint endpoint;  // with the key: kept only here, only while the job runs
  std::atomic<bool> cancel{false};
  int64_t version = 0;
  std::thread thread;
  // Admission: the rate limit and the request budget, shared by the job's workers.
  std::mutex admit_mu;
  Clock::time_point next_request = Clock::now();
  int64_t requests_admitted = 0;
};

namespace {

constexpr int kDefaultConcurrency = 4, kMaxConcurrency = 16;
constexpr double kDefaultRate = 5, kMaxRate = 100;
constexpr int kDefaultRequestsPerWindow = 4, kMaxBudget = 1000000;
constexpr int kDefaultTimeoutMs = 60000, kMaxTimeoutMs = 600000;
constexpr int kMaxKeptFailures = 20;

bool Ended(v1::LabelingState s) { return s != v1::LABELING_STATE_RUNNING && s != v1::LABELING_STATE_UNSPECIFIED; }

}  // namespace

absl::Status ValidateStartLabeling(const v1::StartLabelingRequest& req) {
  if (req.task().empty()) return absl::InvalidArgumentError("task is required");
  const v1::VlmEndpoint& e = req.endpoint();
  if (e.base_url().empty()) return absl::InvalidArgumentError("endpoint.base_url is required (e.g. https://api.openai.com/v1)");
  RETURN_IF_ERROR(vlm::ValidateBaseUrl(e.base_url()));
  if (e.model().empty()) return absl::InvalidArgumentError("endpoint.model is required");
  if (e.timeout_ms() < 0 || e.timeout_ms() > kMaxTimeoutMs)
    return absl::InvalidArgumentError(absl::StrCat("endpoint.timeout_ms must be in [0, ", kMaxTimeoutMs, "], got ", e.timeout_ms()));
  if (req.concurrency() < 0 || req.concurrency() > kMaxConcurrency)
    return absl::InvalidArgumentError(absl::StrCat("concurrency must be in [0, ", kMaxConcurrency, "], got ", req.concurrency()));
  if (!std::isfinite(req.requests_per_second()) || req.requests_per_second() < 0 || req.requests_per_second() > kMaxRate)
    return absl::InvalidArgumentError(
        absl::StrCat("requests_per_second must be in [0, ", kMaxRate, "], got ", req.requests_per_second()));
  if (req.max_requests() < 0 || req.max_requests() > kMaxBudget)
    return absl::InvalidArgumentError(absl::StrCat("max_requests must be in [0, ", kMaxBudget, "], got ", req.max_requests()));
  return absl::OkStatus();
}

v1::StartLabelingRequest Normalized(const v1::StartLabelingRequest& req) {
  v1::StartLabelingRequest r = req;
  r.mutable_endpoint()->clear_api_key();
  if (r.annotator().empty()) r.set_annotator("vlm");
  if (r.concurrency() == 0) r.set_concurrency(kDefaultConcurrency);
  if (r.requests_per_second() == 0) r.set_requests_per_second(kDefaultRate);
  if (r.endpoint().timeout_ms() == 0) r.mutable_endpoint()->set_timeout_ms(kDefaultTimeoutMs);
  return r;  // max_requests 0 is resolved once the windows are counted
}

LabelerEngine::LabelerEngine(LabelerBackend backend) : backend_(std::move(backend)) {}

LabelerEngine::~LabelerEngine() { Stop(); }

void LabelerEngine::Stop() {
  std::vector<Job*> running;
  {
    std::lock_guard<std::mutex> l(mu_);
    stopping_ = true;
    for (auto& [id, job] : jobs_) {
      job->cancel = true;
      running.push_back(job.get());
    }
  }
  changed_.notify_all();
  for (Job* j : running)
    if (j->thread.joinable()) j->thread.join();
}

absl::StatusOr<v1::LabelingJob> LabelerEngine::Start(const v1::StartLabelingRequest& req) {
  RETURN_IF_ERROR(ValidateStartLabeling(req));
  std::lock_guard<std::mutex> l(mu_);
  if (stopping_) return absl::UnavailableError("the labeler is shutting down");
  int running = 0;
  for (const auto& [id, job] : jobs_) running += !Ended(job->state.state());
  if (running >= kMaxRunningJobs)
    return absl::ResourceExhaustedError(absl::StrCat(running, " labelling jobs are running (at most ", kMaxRunningJobs,
                                                     "); wait for one to end"));
  // Forget the oldest ended jobs beyond the bound.
  for (auto it = order_.begin(); order_.size() >= kMaxKeptJobs && it != order_.end();) {
    Job* j = jobs_[*it].get();
    if (!Ended(j->state.state())) {
      ++it;
      continue;
    }
    if (j->thread.joinable()) j->thread.join();
    jobs_.erase(*it);
    it = order_.erase(it);
  }
  auto job = std::make_unique<Job>();
  job->state.set_job_id(util::NewUuid());
  job->state.set_state(v1::LABELING_STATE_RUNNING);
  *job->state.mutable_request() = Normalized(req);
  job->state.set_prompt_version(vlm::kLabelPromptVersion);
  *job->state.mutable_started() = NowTimestamp();
  job->endpoint = req.endpoint();
  Job* raw = job.get();
  const v1::LabelingJob snapshot = raw->state;
  order_.push_back(snapshot.job_id());
  jobs_.emplace(snapshot.job_id(), std::move(job));
  raw->thread = std::thread([this, raw] { Run(raw); });
  return snapshot;
}

absl::StatusOr<v1::LabelingJob> LabelerEngine::Get(const std::string& job_id) {
  std::lock_guard<std::mutex> l(mu_);
  const auto it = jobs_.find(job_id);
  if (it == jobs_.end()) return absl::NotFoundError(absl::StrCat("labelling job '", job_id, "' not found"));
  return it->second->state;
}

absl::StatusOr<v1::LabelingJob> LabelerEngine::Cancel(const std::string& job_id) {
  {
    std::lock_guard<std::mutex> l(mu_);
    const auto it = jobs_.find(job_id);
    if (it == jobs_.end()) return absl::NotFoundError(absl::StrCat("labelling job '", job_id, "' not found"));
    if (Ended(it->second->state.state()))
      return absl::FailedPreconditionError(absl::StrCat("labelling job '", job_id, "' has already ended"));
    it->second->cancel = true;
  }
  changed_.notify_all();
  return Get(job_id);
}

absl::Status LabelerEngine::Watch(const std::string& job_id,
                                  const std::function<bool(const v1::LabelingJob&)>& on_update,
                                  const std::function<bool()>& is_cancelled) {
  int64_t seen = -1;
  while (true) {
    v1::LabelingJob snapshot;
    {
      std::unique_lock<std::mutex> l(mu_);
      const auto it = jobs_.find(job_id);
      if (it == jobs_.end()) return absl::NotFoundError(absl::StrCat("labelling job '", job_id, "' not found"));
      Job* job = it->second.get();
      changed_.wait_for(l, std::chrono::milliseconds(200), [&] { return job->version != seen || stopping_; });
      if (job->version == seen) {
        if (stopping_) return absl::UnavailableError("the labeler is shutting down");
        if (is_cancelled && is_cancelled()) return absl::CancelledError("the watcher left");
        continue;
      }
      seen = job->version;
      snapshot = job->state;
    }
    if (!on_update(snapshot) || Ended(snapshot.state())) return absl::OkStatus();
    if (is_cancelled && is_cancelled()) return absl::CancelledError("the watcher left");
  }
}

void LabelerEngine::Update(Job* job, const std::function<void(v1::LabelingJob&)>& change) {
  {
    std::lock_guard<std::mutex> l(mu_);
    change(job->state);
    ++job->version;
  }
  changed_.notify_all();
}

absl::StatusOr<std::vector<LabelerEngine::Window>> LabelerEngine::PendingWindows(Job* job, const v1::ConceptSet& set) {
  const v1::StartLabelingRequest& req = job->state.request();
  std::vector<v1::Episode> episodes;
  if (!req.episode_id().empty()) {
    ASSIGN_OR_RETURN(v1::Episode e, backend_.get_episode(req.episode_id()));
    if (e.task() != req.task())
      return absl::InvalidArgumentError(
          absl::StrCat("episode '", req.episode_id(), "' is of task '", e.task(), "', not '", req.task(), "'"));
    episodes.push_back(std::move(e));
  } else {
    ASSIGN_OR_RETURN(episodes, backend_.list_episodes(req.task()));
  }
  std::vector<Window> windows;
  int already = 0;
  for (const v1::Episode& e : episodes) {
    ASSIGN_OR_RETURN(std::vector<v1::LabelAnswer> answers, backend_.list_answers(e.episode_id(), req.annotator()));
    std::vector<int> answered;
    for (const v1::LabelAnswer& a : answers)
      if (a.ok() && a.concept_set_version() == set.version()) answered.push_back(a.step());
    ASSIGN_OR_RETURN(std::vector<v1::Frame> frames, backend_.decision_frames(e.episode_id()));
    for (v1::Frame& f : frames) {
      if (!f.has_step()) continue;
      if (std::find(answered.begin(), answered.end(), f.step()) != answered.end()) {
        ++already;
        continue;
      }
      windows.push_back({e.episode_id(), std::move(f)});
    }
    if (job->cancel) return absl::CancelledError("canceled");
  }
  Update(job, [&](v1::LabelingJob& s) {
    s.set_windows_total(static_cast<int>(windows.size()));
    s.set_windows_already_labelled(already);
    if (s.request().max_requests() == 0)
      s.mutable_request()->set_max_requests(
          static_cast<int>(std::min<int64_t>(kMaxBudget, std::max<int64_t>(1, kDefaultRequestsPerWindow * windows.size()))));
  });
  return windows;
}

void LabelerEngine::Run(Job* job) {
  const v1::StartLabelingRequest req = job->state.request();
  absl::Status status = [&]() -> absl::Status {
    ASSIGN_OR_RETURN(v1::ConceptSet set, backend_.get_concept_set(req.task()));
    if (!set.frozen())
      return absl::FailedPreconditionError(absl::StrCat("the concept set of task '", req.task(), "' (version ", set.version(),
                                                        ") is not frozen: review and freeze it before labelling"));
    Update(job, [&](v1::LabelingJob& s) { s.set_concept_set_version(set.version()); });
    ASSIGN_OR_RETURN(std::vector<Window> windows, PendingWindows(job, set));
    LabelWindows(job, set, std::move(windows));
    return absl::OkStatus();
  }();
  job->endpoint.clear_api_key();
  Update(job, [&](v1::LabelingJob& s) {
    *s.mutable_finished() = NowTimestamp();
    if (job->cancel) {
      s.set_state(v1::LABELING_STATE_CANCELED);
      if (s.error().empty()) s.set_error("canceled");
    } else if (!status.ok()) {
      s.set_state(v1::LABELING_STATE_FAILED);
      s.set_error(std::string(status.message()));
    } else if (s.windows_labelled() < s.windows_total()) {
      s.set_state(v1::LABELING_STATE_FAILED);
      if (s.error().empty())
        s.set_error(absl::StrCat(s.windows_total() - s.windows_labelled(), " of ", s.windows_total(),
                                 " windows are left unlabelled (", s.windows_failed(), " failed)"));
    } else {
      s.set_state(v1::LABELING_STATE_SUCCEEDED);
    }
  });
}

// Long by design: the worker pool, the admission (rate and budget), the cache and the stored
// outcome of each window read best in one place.
void LabelerEngine::LabelWindows(Job* job, const v1::ConceptSet& set, std::vector<Window> windows) {
  const v1::StartLabelingRequest& req = job->state.request();
  std::vector<vlm::ConceptQuestion> questions;
  for (const v1::Concept& c : set.concepts()) questions.push_back({c.name(), c.description()});
  const vlm::ChatClient client({.base_url = job->endpoint.base_url(),
                                .api_key = job->endpoint.api_key(),
                                .timeout_ms = req.endpoint().timeout_ms()});
  const auto interval = std::chrono::duration_cast<Clock::duration>(
      std::chrono::duration<double>(1.0 / req.requests_per_second()));
  const int64_t budget = job->state.request().max_requests();
  std::atomic<bool> endpoint_refused{false}, budget_spent{false};
  auto admit = [&]() -> absl::Status {
    if (job->cancel) return absl::CancelledError("canceled");
    if (endpoint_refused) return absl::FailedPreconditionError("the endpoint refused the job's credentials");
    Clock::time_point at;
    {
      std::lock_guard<std::mutex> l(job->admit_mu);
      if (job->requests_admitted >= budget) {
        budget_spent = true;
        return absl::ResourceExhaustedError(absl::StrCat("the job's request budget (", budget, ") is spent"));
      }
      ++job->requests_admitted;
      at = std::max(job->next_request, Clock::now());
      job->next_request = at + interval;
    }
    std::this_thread::sleep_until(at);
    return job->cancel ? absl::CancelledError("canceled") : absl::OkStatus();
  };
  vlm::ImageLabeler labeler(&client, req.endpoint().model(), questions, {}, admit, [job](double s) {
    // Backoff that ends early on cancel.
    const auto until = Clock::now() + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(s));
    while (!job->cancel && Clock::now() < until) std::this_thread::sleep_for(std::chrono::milliseconds(20));
  });

  std::mutex queue_mu;
  std::deque<Window> queue(std::make_move_iterator(windows.begin()), std::make_move_iterator(windows.end()));
  auto label_one = [&](const Window& w) {
    v1::LabelAnswer a;
    a.set_episode_id(w.episode_id);
    a.set_step(w.frame.step());
    a.set_frame_id(w.frame.frame_id());
    a.set_annotator(req.annotator());
    a.set_image_sha256(util::Sha256Hex(w.frame.image()));
    a.set_concept_set_version(set.version());
    a.set_model(req.endpoint().model());
    a.set_prompt_version(vlm::kLabelPromptVersion);
    a.set_job_id(job->state.job_id());
    std::optional<v1::LabelAnswer> cached;
    if (!req.skip_cache()) {
      v1::FindLabelAnswerRequest key;
      key.set_task(req.task());
      key.set_image_sha256(a.image_sha256());
      key.set_concept_set_version(a.concept_set_version());
      key.set_model(a.model());
      key.set_prompt_version(a.prompt_version());
      absl::StatusOr<std::optional<v1::LabelAnswer>> found = backend_.find_answer(key);
      if (found.ok()) cached = *found;
    }
    if (cached) {
      a.set_ok(true);
      *a.mutable_values() = cached->values();
      a.set_raw_reply(cached->raw_reply());
      a.set_from_cache(true);
    } else {
      const vlm::LabelAnswer got = labeler.Label(w.frame.image());
      if (job->cancel) return;  // a canceled request is no answer: the window stays to ask
      if (absl::IsUnauthenticated(got.status) || absl::IsPermissionDenied(got.status)) endpoint_refused = true;
      a.set_ok(got.status.ok());
      for (uint8_t v : got.labels) a.add_values(v);
      if (!got.status.ok()) a.set_failure(std::string(got.status.message()));
      a.set_raw_reply(got.raw_reply);
      a.set_model(req.endpoint().model());
      a.set_prompt_tokens(got.prompt_tokens);
      a.set_completion_tokens(got.completion_tokens);
      a.set_latency_ms(got.latency_ms);
      a.set_requests(got.requests);
      // The budget ends the job, not the window: nothing is stored for it, a later job asks.
      if (!got.status.ok() && budget_spent) {
        Update(job, [&](v1::LabelingJob& s) {
          s.set_requests(s.requests() + got.requests);
          s.set_error(absl::StrCat("the job's request budget (", budget, ") is spent"));
        });
        return;
      }
    }
    absl::StatusOr<v1::LabelAnswer> stored = backend_.put_answer(a);
    Update(job, [&](v1::LabelingJob& s) {
      s.set_requests(s.requests() + a.requests());
      s.set_prompt_tokens(s.prompt_tokens() + a.prompt_tokens());
      s.set_completion_tokens(s.completion_tokens() + a.completion_tokens());
      s.set_latency_ms(s.latency_ms() + a.latency_ms());
      std::string failure;
      if (!stored.ok() && absl::IsAlreadyExists(stored.status())) {
        s.set_windows_labelled(s.windows_labelled() + 1);  // another job answered it first
        return;
      }
      if (!stored.ok()) failure = absl::StrCat("the answer could not be stored: ", stored.status().message());
      else if (!a.ok()) failure = a.failure();
      if (failure.empty()) {
        s.set_windows_labelled(s.windows_labelled() + 1);
        s.set_cache_hits(s.cache_hits() + a.from_cache());
        return;
      }
      s.set_windows_failed(s.windows_failed() + 1);
      if (s.failures_size() < kMaxKeptFailures) {
        v1::WindowFailure* f = s.add_failures();
        f->set_episode_id(a.episode_id());
        f->set_step(a.step());
        f->set_reason(failure);
      }
    });
  };
  std::vector<std::thread> workers;
  const int n = std::max(1, std::min<int>(req.concurrency(), static_cast<int>(queue.size())));
  for (int i = 0; i < n; ++i)
    workers.emplace_back([&] {
      while (!job->cancel && !endpoint_refused && !budget_spent) {
        Window w;
        {
          std::lock_guard<std::mutex> l(queue_mu);
          if (queue.empty()) return;
          w = std::move(queue.front());
          queue.pop_front();
        }
        label_one(w);
      }
    });
  for (std::thread& t : workers) t.join();
  if (endpoint_refused)
    Update(job, [](v1::LabelingJob& s) {
      if (s.error().empty()) s.set_error("the endpoint refused the API key (HTTP 401/403); the job stopped");
    });
}

}  // namespace concepttree::services
