#include "services/common/active_model_refresh.h"

#include <chrono>

#include "absl/flags/flag.h"
#include "services/common/log_fields.h"
#include "services/common/server.h"

ABSL_FLAG(int, model_refresh_ms, 5000,
          "how often this replica asks the store which model is active for each task it serves and "
          "swaps in a newly activated one (0: only on a ReloadModel / ReloadTree call)");

namespace concepttree::services {

ActiveModelRefresh::ActiveModelRefresh(std::string service, int period_ms, std::function<RefreshResult()> refresh)
    : service_(std::move(service)), period_ms_(period_ms), refresh_(std::move(refresh)) {
  if (period_ms_ > 0) thread_ = std::thread([this] { Loop(); });
}

ActiveModelRefresh::~ActiveModelRefresh() {
  {
    std::lock_guard<std::mutex> lock(mu_);
    stop_ = true;
  }
  cv_.notify_all();
  if (thread_.joinable()) thread_.join();
}

void ActiveModelRefresh::Loop() {
  std::string last_error;  // logged once per change, not every period
  std::unique_lock<std::mutex> lock(mu_);
  while (!cv_.wait_for(lock, std::chrono::milliseconds(period_ms_), [this] { return stop_; })) {
    lock.unlock();
    const RefreshResult r = refresh_();
    for (const auto& s : r.swapped) LogLine(service_, LogFields({{"event", "active_model_refreshed"}, {"model", s}}));
    const std::string error = r.error.ok() ? "" : r.error.ToString();
    if (!error.empty() && error != last_error)
      LogLine(service_, LogFields({{"event", "active_model_refresh_failed"}, {"error", error}}));
    last_error = error;
    lock.lock();
  }
}

}  // namespace concepttree::services
