// The simulated VLM behind the OpenAI-compatible chat-completions API, so that the labeler's
// real client is what labels simulated recordings (issue 11). The recording cell remembers
// what its simulated annotator (common/sim/annotator.h, sim-vlm-v1 noise) says about each
// window's first frame, keyed by the SHA-256 of the frame as the store holds it; a request
// whose image has that hash gets that answer as a JSON object of 0/1 values. An image it has
// not seen: 503 with Retry-After while windows are still on their way to the store, else 422.
//
//   auto vlm = SimVlmEndpoint::Start("127.0.0.1:50058", "sim-vlm-v1", log);
//   (*vlm)->Remember(sha256_hex, {{"door_open", 1}, {"cup_visible", 0}});
//   // ctree label --endpoint http://127.0.0.1:50058/v1 --model sim-vlm-v1 ...
//
// Thread-safety: Remember and the server's handlers may run concurrently.
#pragma once

#include <atomic>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include "absl/status/statusor.h"

namespace httplib {
class Server;
}

namespace concepttree::simctl {

class SimVlmEndpoint {
 public:
  // `listen`: host:port (port 0: any free port). `pending`: windows not yet remembered.
  static absl::StatusOr<std::unique_ptr<SimVlmEndpoint>> Start(const std::string& listen, std::string model,
                                                               std::function<void(const std::string&)> log,
                                                               std::function<int()> pending = nullptr);
  ~SimVlmEndpoint();
  // Stops serving (Remember still works); the destructor calls it.
  void Stop();

  std::string base_url() const;
  void Remember(const std::string& image_sha256, std::vector<std::pair<std::string, int>> values);
  int64_t answered() const { return answered_; }

 private:
  SimVlmEndpoint() = default;
  void Handle(const std::string& body, int* status, std::string* reply, std::string* retry_after);

  std::unique_ptr<httplib::Server> server_;
  std::thread thread_;
  std::string host_;
  int port_ = 0;
  std::string model_;
  std::function<void(const std::string&)> log_;
  std::function<int()> pending_;
  mutable std::mutex mu_;
  std::map<std::string, std::vector<std::pair<std::string, int>>> answers_;
  std::atomic<int64_t> answered_{0};
};

}  // namespace concepttree::simctl
