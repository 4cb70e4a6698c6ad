#include <mutex>
#include "common/experiment/progress.h"

#include <unistd.h>

#include <algorithm>
#include <cstdio>

namespace concepttree::experiment {

ProgressBar::ProgressBar(int64_t total, bool enabled)
    : total_(std::max<int64_t>(1, total)),
      enabled_(enabled),
      tty_(isatty(fileno(stderr)) != 0),
      start_(std::chrono::steady_clock::now()),
      last_draw_(start_ - std::chrono::seconds(1)) {}

void ProgressBar::SetTotal(int64_t total) {
  std::lock_guard<std::mutex> lock(mu_);
  total_ = std::max<int64_t>(1, total);
}

double ProgressBar::elapsed_seconds() const {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
}

std::string ProgressBar::FormatDuration(double s) {
  const long t = std::max(0L, static_cast<long>(s + 0.5));
  char buf[32];
  if (t >= 3600)
    std::snprintf(buf, sizeof buf, "%ld:%02ld:%02ld", t / 3600, (t / 60) % 60, t % 60);
  else
    std::snprintf(buf, sizeof buf, "%ld:%02ld", t / 60, t % 60);
  return buf;
}

void ProgressBar::Advance(int64_t units, const std::string& label) {
  std::lock_guard<std::mutex> lock(mu_);
  done_ = std::min(total_, done_ + std::max<int64_t>(0, units));
  label_ = label;
  Draw(false);
}

void ProgressBar::SetLabel(const std::string& label) {
  std::lock_guard<std::mutex> lock(mu_);
  label_ = label;
  Draw(false);
}

void ProgressBar::Finish(const std::string& label) {
  std::lock_guard<std::mutex> lock(mu_);
  done_ = total_;
  label_ = label;
  Draw(true);
  if (enabled_ && tty_) std::fputc('\n', stderr);
}

void ProgressBar::Draw(bool force) {
  if (!enabled_) return;
  const auto now = std::chrono::steady_clock::now();
  const double frac = static_cast<double>(done_) / static_cast<double>(total_);
  const int percent = static_cast<int>(frac * 100.0);
  if (!tty_) {
    // A line per 5%, and at least one a minute while something moves.
    if (!force && percent < last_line_percent_ + 5 && now - last_draw_ < std::chrono::seconds(60)) return;
    last_line_percent_ = percent;
  } else if (!force && now - last_draw_ < std::chrono::milliseconds(100)) {
    return;
  }
  last_draw_ = now;
  const double el = elapsed_seconds();
  const std::string eta = frac > 0.005 && frac < 1.0 ? FormatDuration(el / frac - el) : "--:--";
  constexpr int kWidth = 28;
  const int filled = static_cast<int>(frac * kWidth);
  std::string bar(static_cast<size_t>(filled), '#');
  bar.append(static_cast<size_t>(kWidth - filled), '.');
  std::string label = label_;
  if (label.size() > 60) label = label.substr(0, 57) + "...";
  std::fprintf(stderr, "%s[%s] %3d%%  %s elapsed, ETA %s  %-60s%s", tty_ ? "\r" : "", bar.c_str(), percent,
               FormatDuration(el).c_str(), eta.c_str(), label.c_str(), tty_ ? "" : "\n");
  std::fflush(stderr);
}

}  // namespace concepttree::experiment
