#include "services/sim_controller/sim_cell.h"

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"

namespace concepttree::simctl {
namespace {

int64_t NowUnixNs() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::system_clock::now().time_since_epoch())
      .count();
}

// Sleeps until `until`, waking every few ms to ask `stop`; returns its reason if it fired.
std::string SleepUntil(std::chrono::steady_clock::time_point until, const std::function<std::string()>& stop) {
  while (true) {
    std::string why = stop();
    if (!why.empty()) return why;
    const auto now = std::chrono::steady_clock::now();
    if (now >= until) return "";
    std::this_thread::sleep_for(std::min<std::chrono::steady_clock::duration>(until - now, std::chrono::milliseconds(5)));
  }
}

bool PastWallDeadline(const google::protobuf::Timestamp& ts) {
  if (ts.seconds() == 0 && ts.nanos() == 0) return false;
  return NowUnixNs() > ts.seconds() * 1000000000 + ts.nanos();
}

constexpr uint64_t kIdleKeyBase = 1000000000ull;
// Frame keys (sensor noise, camera shake) of the frames a skill plays after its window.
constexpr uint64_t kAfterWindowKeyBase = 2000000000ull;

}  // namespace

absl::StatusOr<FaultSpec> ParseFault(const std::string& kind, int step) {
  FaultSpec f;
  f.step = step;
  if (kind.empty() || kind == "none") f.kind = FaultSpec::Kind::kNone;
  else if (kind == "slow_skill") f.kind = FaultSpec::Kind::kSlowSkill;
  else if (kind == "drop_stream") f.kind = FaultSpec::Kind::kDropStream;
  else if (kind == "abort_skill") f.kind = FaultSpec::Kind::kAbortSkill;
  else if (kind == "silent") f.kind = FaultSpec::Kind::kSilent;
  else
    return absl::InvalidArgumentError(absl::StrCat(
        "unknown fault '", kind, "' (none, slow_skill, drop_stream, abort_skill or silent)"));
  return f;
}

absl::StatusOr<std::unique_ptr<SimCell>> SimCell::Create(const SimCellOptions& options, FrameSink sink) {
  auto task = sim::FindTask(options.task);
  if (!task.ok()) return task.status();
  if (!(options.fps > 0)) return absl::InvalidArgumentError(absl::StrCat("fps must be > 0, got ", options.fps));
  if (options.idle_fps < 0) return absl::InvalidArgumentError("idle_fps must be >= 0");
  std::unique_ptr<SimCell> cell(new SimCell(options, *task, std::move(sink)));
  std::lock_guard<std::mutex> lock(cell->mu_);
  cell->ResetSceneLocked(options.seed);
  return cell;
}

SimCell::SimCell(const SimCellOptions& options, const sim::TaskSpec* task, FrameSink sink)
    : options_(options), task_(task), sink_(std::move(sink)), state_(sim::State::Initial(task->task_id)) {}

SimCell::~SimCell() { StopIdleCamera(); }

void SimCell::ResetSceneLocked(uint64_t seed) {
  if (!has_scene_ || seed != scene_seed_) {
    model_ = std::make_unique<sim::SceneModel>(task_->task_id, sim::SampleVariation(task_->task_id, options_.split, seed));
    renderer_ = std::make_unique<sim::Renderer>(model_->layout(), model_->variation());
    scene_seed_ = seed;
    has_scene_ = true;
  }
  state_ = sim::State::Initial(task_->task_id);
  pose_ = model_->RestPose(state_);
}

int64_t SimCell::EmitLocked(const sim::ScenePose& pose, uint64_t key, const std::string& episode, int step,
                            int window_index) {
  const int64_t seq = next_sequence_++;
  last_emit_ = Clock::now();
  if (camera_dropped_ || !sink_) return seq;
  CameraFrame f;
  f.rgb = renderer_->Render(pose, key);
  f.episode_id = episode;
  f.sequence = seq;
  f.step = step;
  f.window_index = window_index;
  f.capture_unix_ns = NowUnixNs();
  sink_(std::move(f));
  return seq;
}

std::vector<std::string> SimCell::Skills() const { return task_->skills; }
std::vector<std::string> SimCell::Tasks() const { return {task_->id}; }

std::string SimCell::Description() const {
  return absl::StrFormat("simulated Panda cell (ct_sim), task %s, split %s, seed %d, %.0f fps", task_->id,
                         std::string(sim::SplitName(options_.split)), options_.seed, options_.fps);
}

bool SimCell::AtObservationPose() const {
  std::lock_guard<std::mutex> lock(mu_);
  return !executing_ && !estopped_;
}

v1::EpisodeReady SimCell::BeginEpisode(const v1::EpisodeBegin& begin) {
  v1::EpisodeReady r;
  r.set_episode_id(begin.episode_id());
  auto t = sim::FindTask(begin.task());
  if (!t.ok() || (*t)->id != task_->id) {
    r.set_ok(false);
    r.set_reason(absl::StrCat("this simulated cell runs task '", task_->id, "', not '", begin.task(), "'"));
    return r;
  }
  std::lock_guard<std::mutex> lock(mu_);
  const uint64_t seed = begin.seed() != 0 ? begin.seed() : options_.seed + episodes_started_;
  ++episodes_started_;
  ResetSceneLocked(seed);
  estopped_ = false;
  episode_ = begin.episode_id();
  const int64_t seq = EmitLocked(pose_, 0, episode_, 0, 0);
  r.set_ok(true);
  r.set_at_observation_pose(true);
  r.set_observation_sequence(seq);
  return r;
}

void SimCell::EndEpisode(const v1::EpisodeEnd& end) {
  std::lock_guard<std::mutex> lock(mu_);
  if (episode_ == end.episode_id()) episode_.clear();
}

void SimCell::EStop(const std::string&) {
  std::lock_guard<std::mutex> lock(mu_);
  estopped_ = true;  // the arm stops where it is until the next episode resets the cell
}

SkillOutcome SimCell::Interrupted(v1::CommandState state, const std::string& reason, const sim::State& before) {
  std::lock_guard<std::mutex> lock(mu_);
  executing_ = false;
  SkillOutcome out;
  out.state = state;
  out.reason = reason;
  if (estopped_) {
    out.at_observation_pose = false;  // frozen mid-skill
    return out;
  }
  // The skill's effect did not happen; the arm returns to the observation pose.
  state_ = before;
  pose_ = model_->RestPose(state_);
  out.at_observation_pose = true;
  out.observation_sequence = EmitLocked(pose_, kIdleKeyBase + static_cast<uint64_t>(next_sequence_), "", -1, -1);
  return out;
}

// Long by design: one skill played frame by frame with its camera, progress and stop checks.
SkillOutcome SimCell::Execute(const v1::SkillCommand& cmd, const std::function<std::string()>& stop,
                              const std::function<void(double)>& progress) {
  const int step = cmd.step();
  const bool fault = options_.fault.Hits(step);
  std::unique_lock<std::mutex> lock(mu_);
  SkillOutcome out;
  if (estopped_) {
    out.state = v1::COMMAND_STATE_ABORTED;
    out.reason = "the arm is stopped by an e-stop; the next episode resets the cell";
    out.at_observation_pose = false;
    return out;
  }
  if (!cmd.episode_id().empty() && cmd.episode_id() != episode_) {
    out.state = v1::COMMAND_STATE_ABORTED;
    out.reason = absl::StrCat("command for episode ", cmd.episode_id(), " but the cell runs ",
                              episode_.empty() ? "no episode" : episode_);
    return out;
  }
  auto next = state_.Apply(cmd.skill());
  if (!next.ok()) {
    // Preconditions (or the library) refuse it: nothing moves.
    out.state = v1::COMMAND_STATE_ABORTED;
    out.reason = std::string(next.status().message());
    return out;
  }
  const sim::State before = state_;
  if (fault && options_.fault.kind == FaultSpec::Kind::kSilent) {
    silent_ = true;
    lock.unlock();
    std::string why;
    while ((why = stop()).empty()) std::this_thread::sleep_for(std::chrono::milliseconds(10));
    silent_ = false;
    return Interrupted(v1::COMMAND_STATE_CANCELED, why, before);
  }
  double period_s = 1.0 / options_.fps;
  if (fault && options_.fault.kind == FaultSpec::Kind::kSlowSkill) period_s *= options_.fault.slow_factor;
  executing_ = true;
  lock.unlock();

  const auto t0 = Clock::now();
  const auto period = std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(period_s));
  // The whole skill plays (kSkillFrames); the first kWindowFrames are its window and go out
  // tagged with the episode, step and window index, the rest as plain camera frames, so the
  // recording keeps each skill's window as the paper does (App. A.4).
  for (int f = 1; f < sim::kSkillFrames; ++f) {
    if (std::string why = SleepUntil(t0 + f * period, stop); !why.empty())
      return Interrupted(v1::COMMAND_STATE_CANCELED, why, before);
    if (PastWallDeadline(cmd.deadline()))
      return Interrupted(v1::COMMAND_STATE_ABORTED,
                         absl::StrFormat("deadline exceeded at frame %d of %d (the skill plays at %.1f fps)", f,
                                         sim::kSkillFrames, 1.0 / period_s),
                         before);
    if (fault && options_.fault.kind == FaultSpec::Kind::kAbortSkill && f == sim::kWindowFrames / 2)
      return Interrupted(v1::COMMAND_STATE_ABORTED,
                         absl::StrCat("fault injection: abort_skill at step ", step, " (frame ", f, " of ",
                                      sim::kSkillFrames, ")"),
                         before);
    {
      std::lock_guard<std::mutex> l(mu_);
      pose_ = model_->WindowPose(before, cmd.skill(), *next, f);
      const uint64_t s = static_cast<uint64_t>(std::max(step, 0));
      if (f < sim::kWindowFrames)
        EmitLocked(pose_, static_cast<uint64_t>(sim::kWindowFrames) * s + f, episode_, step, f);
      else
        EmitLocked(pose_, kAfterWindowKeyBase + static_cast<uint64_t>(sim::kSkillFrames) * s + f, "", -1, -1);
    }
    if (f % 5 == 0 && progress) progress(static_cast<double>(f) / (sim::kSkillFrames - 1));
  }
  std::lock_guard<std::mutex> l(mu_);
  state_ = *next;
  pose_ = model_->RestPose(state_);
  const bool goal = state_.IsGoal();
  if (fault && options_.fault.kind == FaultSpec::Kind::kDropStream) camera_dropped_ = true;
  // Frame 0 of the next window: the arm is back at the observation pose.
  out.observation_sequence =
      EmitLocked(pose_, static_cast<uint64_t>(sim::kWindowFrames) * static_cast<uint64_t>(std::max(step, 0) + 1),
                 goal ? "" : episode_, goal ? -1 : step + 1, goal ? -1 : 0);
  executing_ = false;
  out.state = v1::COMMAND_STATE_SUCCEEDED;
  out.at_observation_pose = true;
  out.task_complete = goal;
  return out;
}

void SimCell::StartIdleCamera() {
  if (idle_.joinable() || options_.idle_fps <= 0) return;
  stop_idle_ = false;
  idle_ = std::thread([this] { IdleLoop(); });
}

void SimCell::StopIdleCamera() {
  stop_idle_ = true;
  if (idle_.joinable()) idle_.join();
}

void SimCell::IdleLoop() {
  const auto interval = std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(1.0 / options_.idle_fps));
  while (!stop_idle_) {
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
    std::lock_guard<std::mutex> lock(mu_);
    if (executing_ || camera_dropped_ || Clock::now() - last_emit_ < interval) continue;
    EmitLocked(pose_, kIdleKeyBase + static_cast<uint64_t>(next_sequence_), "", -1, -1);
  }
}

sim::ConceptTruth SimCell::DecisionTruth() const {
  std::lock_guard<std::mutex> lock(mu_);
  return sim::EvaluateConcepts(model_->layout(), model_->RestPose(state_));
}

uint64_t SimCell::scene_seed() const {
  std::lock_guard<std::mutex> lock(mu_);
  return scene_seed_;
}

std::string SimCell::StateString() const {
  std::lock_guard<std::mutex> lock(mu_);
  return state_.DebugString();
}

}  // namespace concepttree::simctl
