// Keeps a replica on its tasks' active models. Activation reaches one replica of the concept
// and the policy service directly (the trainer's ReloadModel / ReloadTree call); every replica
// also asks the store every --model_refresh_ms which model is active for each task it serves
// and swaps in a new one, so replicas behind a Kubernetes Service converge within that period.
//
//   ActiveModelRefresh refresh("policy", absl::GetFlag(FLAGS_model_refresh_ms),
//                              [&] { return engine.RefreshActive(); });
//   return m.Serve({&impl});   // the refresh thread stops when `refresh` goes out of scope
//
// Thread-safety: the callback runs on the refresh's own thread.
#pragma once

#include <condition_variable>
#include <functional>
#include <mutex>
#include <string>
#include <thread>

#include "absl/flags/declare.h"
#include "services/common/model_source.h"

ABSL_DECLARE_FLAG(int, model_refresh_ms);

namespace concepttree::services {

class ActiveModelRefresh {
 public:
  // period_ms <= 0: no refresh thread (activation then reaches only the replica it is sent to).
  ActiveModelRefresh(std::string service, int period_ms, std::function<RefreshResult()> refresh);
  ~ActiveModelRefresh();
  ActiveModelRefresh(const ActiveModelRefresh&) = delete;
  ActiveModelRefresh& operator=(const ActiveModelRefresh&) = delete;

 private:
  void Loop();

  const std::string service_;
  const int period_ms_;
  const std::function<RefreshResult()> refresh_;
  std::mutex mu_;
  std::condition_variable cv_;
  bool stop_ = false;
  std::thread thread_;
};

}  // namespace concepttree::services
