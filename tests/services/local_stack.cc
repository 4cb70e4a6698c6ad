#include "tests/services/local_stack.h"

#include <fcntl.h>
#include <netinet/in.h>
#include <signal.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <thread>

#include "absl/strings/str_cat.h"
#include "common/util/csv.h"
#include "common/util/status_macros.h"
#include "grpc/health/v1/health.grpc.pb.h"
#include "services/common/server.h"
#include "services/common/service_catalog.h"
#include "tests/services/service_process.h"

namespace concepttree::testing {

int FreeLoopbackPort() {
  const int fd = socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  a.sin_port = 0;
  if (bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof(a)) != 0) {
    close(fd);
    return 0;
  }
  socklen_t len = sizeof(a);
  getsockname(fd, reinterpret_cast<sockaddr*>(&a), &len);
  const int port = ntohs(a.sin_port);
  close(fd);
  return port;
}

std::string BinaryDir() {
  const char* b = std::getenv("CT_BINARY_DIR");
  return std::string(b ? b : ".") + "/bin";
}

std::string MakeTestCertificates(const std::string& identities) {
  char tmpl[] = "/tmp/ct_certs_XXXXXX";
  if (!mkdtemp(tmpl)) return "";
  const char* src = std::getenv("CT_SOURCE_DIR");
  const std::string cmd =
      absl::StrCat(src ? src : ".", "/scripts/make_certs.sh ", tmpl, " ", identities, " > /dev/null");
  if (std::system(cmd.c_str()) != 0) {
    std::filesystem::remove_all(tmpl);
    return "";
  }
  return tmpl;
}

namespace {

bool Healthy(const std::string& addr) {
  auto stub = grpc::health::v1::Health::NewStub(services::MakeChannel(addr));
  grpc::ClientContext ctx;
  services::SetDeadline(&ctx, 300);
  grpc::health::v1::HealthCheckRequest req;
  grpc::health::v1::HealthCheckResponse resp;
  return stub->Check(&ctx, req, &resp).ok() && resp.status() == grpc::health::v1::HealthCheckResponse::SERVING;
}

}  // namespace

absl::StatusOr<std::unique_ptr<LocalStack>> LocalStack::Start(const std::vector<std::string>& services,
                                                              const std::string& data_dir,
                                                              const std::string& tls_dir) {
  std::unique_ptr<LocalStack> s(new LocalStack);
  s->data_dir_ = data_dir;
  s->tls_dir_ = tls_dir;
  if (s->data_dir_.empty()) {
    char tmpl[] = "/tmp/ct_stack_XXXXXX";
    if (!mkdtemp(tmpl)) return absl::InternalError("mkdtemp failed");
    s->data_dir_ = tmpl;
  }
  // A service that is not started still needs an address its dependents can be given (they
  // will find nothing there); a started one binds port 0 and its real address replaces this.
  for (const auto& name : {"store", "concept", "policy", "ingest", "trainer", "gateway"})
    s->addresses_[name] = absl::StrCat("127.0.0.1:", FreeLoopbackPort());
  for (const auto& name : services) {
    RETURN_IF_ERROR(s->Launch(name));
    s->order_.push_back(name);
  }
  return s;
}

absl::Status LocalStack::Launch(const std::string& name) {
  const services::ServiceEntry* entry = services::FindService(name);
  if (entry == nullptr) return absl::InvalidArgumentError(absl::StrCat("unknown service ", name));
  const std::string bin = BinaryDir() + "/" + entry->binary;
  if (!std::filesystem::exists(bin)) return absl::NotFoundError(absl::StrCat(bin, " is not built"));
  // A restart listens where the service was, so its peers find it again.
  const auto known = addresses_.find(name);
  const std::string listen = known != addresses_.end() && !known->second.empty() ? known->second : "127.0.0.1:0";
  std::vector<std::string> args = {bin, "--listen", listen};
  if (tls_dir_.empty()) {
    args.push_back("--insecure");
  } else {
    args.insert(args.end(), {"--tls_dir", tls_dir_});
  }
  const auto peers = services::PeerArguments(name, [this](const std::string& peer) { return addresses_[peer]; });
  args.insert(args.end(), peers.begin(), peers.end());
  if (name == "store") args.insert(args.end(), {"--db", data_dir_ + "/store.db"});
  if (name == "gateway") args.insert(args.end(), {"--estop_state", data_dir_ + "/gateway_estop.json"});
  // A restart appends to the log; its listening line is looked for after what is there.
  const std::string log = data_dir_ + "/" + name + ".log";
  std::error_code ec;
  const auto before = std::filesystem::exists(log, ec) ? std::filesystem::file_size(log, ec) : 0;
  const pid_t pid = SpawnWithLog(args, log);
  pids_[name] = pid;
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(30);
  std::string bound;
  while (bound.empty() || !Healthy(bound)) {
    if (!Running(name) || std::chrono::steady_clock::now() > deadline)
      return absl::UnavailableError(absl::StrCat(name, " did not become healthy; log:\n", Log(name)));
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
    if (bound.empty()) bound = ListeningAddressInLog(log, static_cast<size_t>(before));
  }
  addresses_[name] = bound;
  return absl::OkStatus();
}

std::pair<int, std::string> RunCtree(const std::vector<std::string>& args) {
  std::string cmd = "'" + BinaryDir() + "/ctree'";
  for (const auto& a : args) cmd += " '" + a + "'";
  cmd += " 2>&1";
  std::string out;
  FILE* p = popen(cmd.c_str(), "r");
  if (!p) return {-1, "popen failed"};
  char buf[4096];
  size_t n;
  while ((n = fread(buf, 1, sizeof buf, p)) > 0) out.append(buf, n);
  const int status = pclose(p);
  return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, out};
}

int LocalStack::Pid(const std::string& name) const {
  const auto it = pids_.find(name);
  return it == pids_.end() ? 0 : it->second;
}

void LocalStack::Kill(const std::string& name) {
  auto it = pids_.find(name);
  if (it == pids_.end() || it->second <= 0) return;
  kill(it->second, SIGKILL);
  waitpid(it->second, nullptr, 0);
  it->second = 0;
}

absl::Status LocalStack::Restart(const std::string& name) {
  if (Running(name)) return absl::FailedPreconditionError(absl::StrCat(name, " is still running"));
  return Launch(name);
}

LocalStack::~LocalStack() {
  for (auto it = order_.rbegin(); it != order_.rend(); ++it) Stop(*it);
}

void LocalStack::Stop(const std::string& name) {
  auto it = pids_.find(name);
  if (it == pids_.end() || it->second <= 0) return;
  const int pid = it->second;
  kill(pid, SIGTERM);
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(10);
  while (std::chrono::steady_clock::now() < deadline) {
    if (waitpid(pid, nullptr, WNOHANG) == pid) {
      it->second = 0;
      return;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  kill(pid, SIGKILL);
  waitpid(pid, nullptr, 0);
  it->second = 0;
}

std::string LocalStack::Address(const std::string& service) const {
  auto it = addresses_.find(service);
  return it == addresses_.end() ? "" : it->second;
}

bool LocalStack::Running(const std::string& service) const {
  auto it = pids_.find(service);
  if (it == pids_.end() || it->second <= 0) return false;
  return waitpid(it->second, nullptr, WNOHANG) == 0;
}

std::string LocalStack::Log(const std::string& service) const {
  auto t = util::ReadFile(data_dir_ + "/" + service + ".log");
  return t.ok() ? *t : "(no log)";
}

}  // namespace concepttree::testing
