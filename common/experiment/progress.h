// A progress bar on stderr for long offline runs.
//
//   ProgressBar bar(total_units, /*enabled=*/true);
//   bar.Advance(5, "heat-bread seed 2/5: trees");   // redraws (at most every 100 ms)
//   bar.Finish("done");
//
// On a terminal the bar redraws in place ("\r"); otherwise (a log file, CTest) it prints one
// line per 5% (and at least one a minute) so logs stay short. Units are rough work estimates;
// the ETA assumes they take equal time.
//
// Thread-safety: not thread-safe; use it from the thread that runs the work.
#pragma once

#include <chrono>
#include <cstdint>
#include <mutex>
#include <string>

namespace concepttree::experiment {

class ProgressBar {
 public:
  ProgressBar(int64_t total, bool enabled);
  void SetTotal(int64_t total);
  void Advance(int64_t units, const std::string& label);
  void SetLabel(const std::string& label);  // redraw without progress
  void Finish(const std::string& label);
  int64_t done() const {
    std::lock_guard<std::mutex> lock(mu_);
    return done_;
  }
  double elapsed_seconds() const;

  // "1:05" / "1:02:03".
  static std::string FormatDuration(double seconds);

 private:
  void Draw(bool force);  // with mu_ held

  mutable std::mutex mu_;  // the bar is advanced from the seed workers

  int64_t total_;
  int64_t done_ = 0;
  bool enabled_;
  bool tty_;
  int last_line_percent_ = -5;
  std::string label_;
  std::chrono::steady_clock::time_point start_;
  std::chrono::steady_clock::time_point last_draw_;
};

}  // namespace concepttree::experiment
