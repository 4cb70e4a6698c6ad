// ctree stack up | down | status: the services as local processes from build/bin/.
#include <fcntl.h>
#include <signal.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <thread>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_split.h"
#include "common/util/csv.h"
#include "common/util/status_macros.h"
#include "services/common/security.h"
#include "services/common/service_catalog.h"
#include "tools/ctree/client.h"
#include "tools/ctree/command.h"

namespace concepttree::cli {
namespace {

namespace fs = std::filesystem;

using services::ServiceCatalog;
using services::ServiceEntry;

std::string BinDir() {
  std::error_code ec;
  const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
  return ec ? std::string("build/bin") : exe.parent_path().string();
}

std::string PidFile(const std::string& data, const std::string& name) { return data + "/run/" + name + ".pid"; }

int ReadPid(const std::string& path) {
  auto t = util::ReadFile(path);
  if (!t.ok()) return 0;
  return std::atoi(t->c_str());
}

bool Alive(int pid) { return pid > 0 && kill(pid, 0) == 0; }

std::vector<std::string> ArgsFor(const ServiceEntry& s, const StackAddresses& a, const std::string& data,
                                 bool sync_full) {
  std::vector<std::string> v = {"--listen", a.Of(s.name)};
  // Mutual TLS with the stack's certificates, or plaintext on loopback (Up checks the host).
  if (a.tls_dir.empty()) {
    v.push_back("--insecure");
  } else {
    v.insert(v.end(), {"--tls_dir", a.tls_dir});
  }
  const auto peers = services::PeerArguments(s.name, [&a](const std::string& peer) { return a.Of(peer); });
  v.insert(v.end(), peers.begin(), peers.end());
  if (s.name == "store") {
    // Episodes are imported from the project directory `stack up` runs in (and below it).
    std::error_code ec;
    const std::string here = fs::current_path(ec).string();
    v.insert(v.end(), {"--db", data + "/store.db", "--import_root", ec ? data : here});
    if (sync_full) v.push_back("--sync_full");
  }
  if (s.name == "gateway") v.insert(v.end(), {"--estop_state", data + "/gateway_estop.json"});
  return v;
}

absl::StatusOr<int> Spawn(const std::string& bin, const std::vector<std::string>& args, const std::string& log) {
  const pid_t pid = fork();
  if (pid < 0) return absl::InternalError("fork failed");
  if (pid == 0) {
    setsid();  // survive the ctree process; stopped by `ctree stack down`
    const int fd = open(log.c_str(), O_WRONLY | O_CREAT | O_APPEND, 0644);
    if (fd >= 0) {
      dup2(fd, 1);
      dup2(fd, 2);
      close(fd);
    }
    const int devnull = open("/dev/null", O_RDONLY);
    if (devnull >= 0) dup2(devnull, 0);
    std::vector<char*> argv;
    argv.push_back(const_cast<char*>(bin.c_str()));
    for (const auto& a : args) argv.push_back(const_cast<char*>(a.c_str()));
    argv.push_back(nullptr);
    execv(bin.c_str(), argv.data());
    _exit(127);
  }
  return static_cast<int>(pid);
}

absl::Status Up(Args& a) {
  const std::string data = a.Get("data", "var/ctree");
  ASSIGN_OR_RETURN(StackAddresses addr, AddressesFromFlags(a, /*allow_base_port=*/true));
  const std::string only = a.Get("services", "");
  ASSIGN_OR_RETURN(int timeout_s, a.Int("timeout", 30));
  const bool sync_full = a.Bool("sync-full");
  RETURN_IF_ERROR(a.CheckAllUsed());
  if (addr.tls_dir.empty() && !services::IsLoopbackAddress(addr.gateway))
    return absl::InvalidArgumentError(
        absl::StrCat("--host ", addr.gateway,
                     " is not loopback: a stack reachable from elsewhere needs --tls-dir DIR "
                     "(certificates from scripts/make_certs.sh DIR)"));
  std::error_code ec;
  fs::create_directories(data + "/run", ec);
  fs::create_directories(data + "/logs", ec);
  if (ec) return absl::PermissionDeniedError(absl::StrCat("cannot create ", data, ": ", ec.message()));
  RETURN_IF_ERROR(SaveAddresses(data, addr));
  const std::string bin = BinDir();
  std::vector<std::string> wanted;
  if (!only.empty()) wanted = absl::StrSplit(only, ',');
  for (const auto& s : ServiceCatalog()) {
    if (!wanted.empty() && std::find(wanted.begin(), wanted.end(), s.name) == wanted.end()) continue;
    const std::string path = bin + "/" + s.binary;
    if (!fs::exists(path)) {
      if (!wanted.empty()) return absl::NotFoundError(absl::StrCat(path, " is not built"));
      std::printf("%-8s not built (%s), skipped\n", s.name.c_str(), path.c_str());
      continue;
    }
    const int old = ReadPid(PidFile(data, s.name));
    if (Alive(old)) {
      std::printf("%-8s already running (pid %d)\n", s.name.c_str(), old);
      continue;
    }
    ASSIGN_OR_RETURN(int pid, Spawn(path, ArgsFor(s, addr, data, sync_full), data + "/logs/" + s.name + ".log"));
    RETURN_IF_ERROR(util::WriteFile(PidFile(data, s.name), absl::StrCat(pid, "\n")));
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(timeout_s);
    bool healthy = false;
    while (std::chrono::steady_clock::now() < deadline) {
      if (!Alive(pid)) {
        int st = 0;
        waitpid(pid, &st, WNOHANG);
        return absl::UnavailableError(absl::StrCat(s.name, " exited at start; see ", data, "/logs/", s.name, ".log"));
      }
      if (CheckHealth(addr.Of(s.name), 500) == "SERVING") {
        healthy = true;
        break;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
    }
    if (!healthy)
      return absl::DeadlineExceededError(absl::StrCat(s.name, " did not become healthy within ", timeout_s,
                                                      " s; see ", data, "/logs/", s.name, ".log"));
    std::printf("%-8s up   pid %-7d %s\n", s.name.c_str(), pid, addr.Of(s.name).c_str());
  }
  return absl::OkStatus();
}

absl::Status Down(Args& a) {
  const std::string data = a.Get("data", "var/ctree");
  RETURN_IF_ERROR(a.CheckAllUsed());
  // Reverse order: dependants first.
  for (auto it = ServiceCatalog().rbegin(); it != ServiceCatalog().rend(); ++it) {
    const int pid = ReadPid(PidFile(data, it->name));
    if (!Alive(pid)) {
      std::remove(PidFile(data, it->name).c_str());
      continue;
    }
    kill(pid, SIGTERM);
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(10);
    while (Alive(pid) && std::chrono::steady_clock::now() < deadline) {
      waitpid(pid, nullptr, WNOHANG);
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
    if (Alive(pid)) {
      kill(pid, SIGKILL);
      std::printf("%-8s killed (did not stop within 10 s)\n", it->name.c_str());
    } else {
      std::printf("%-8s stopped\n", it->name.c_str());
    }
    std::remove(PidFile(data, it->name).c_str());
  }
  return absl::OkStatus();
}

absl::Status Status(Args& a) {
  const std::string data = a.Get("data", "var/ctree");
  RETURN_IF_ERROR(a.CheckAllUsed());
  auto addr = LoadAddresses(data);
  StackAddresses ad = addr.ok() ? *addr : StackAddresses{};
  RETURN_IF_ERROR(UseTls(ad.tls_dir, "operator"));
  std::printf("%-8s %-8s %-22s %s\n", "service", "pid", "address", "health");
  for (const auto& s : ServiceCatalog()) {
    const int pid = ReadPid(PidFile(data, s.name));
    const std::string health = CheckHealth(ad.Of(s.name), 1000);
    std::printf("%-8s %-8s %-22s %s\n", s.name.c_str(), Alive(pid) ? std::to_string(pid).c_str() : "-",
                ad.Of(s.name).c_str(), health.c_str());
  }
  return absl::OkStatus();
}

// One service's gRPC health, for container health checks and scripts: exit 0 only when SERVING.
absl::Status Health(Args& a) {
  if (a.positional().size() != 1) return absl::InvalidArgumentError("usage: ctree health ADDR (one address, e.g. 127.0.0.1:50054)");
  const std::string address = a.positional()[0];
  auto timeout = a.Int("timeout-ms", 2000);
  if (!timeout.ok()) return timeout.status();
  if (*timeout <= 0 || *timeout > 60000) return absl::InvalidArgumentError("--timeout-ms must be in 1..60000");
  const std::string tls_dir = a.Get("tls-dir", "");
  const std::string identity = a.Get("identity", "operator");
  RETURN_IF_ERROR(a.CheckAllUsed());
  RETURN_IF_ERROR(UseTls(tls_dir, identity));
  const std::string health = CheckHealth(address, *timeout);
  std::printf("%s %s\n", address.c_str(), health.c_str());
  if (health != "SERVING") return absl::UnavailableError(absl::StrCat(address, " is not serving: ", health));
  return absl::OkStatus();
}

std::vector<Command> StackCommands() {
  const std::string common =
      "  --data DIR (default var/ctree): database, logs, pid files and the stack's addresses.\n";
  return {
      {"stack", "up", "start the services from build/bin and wait for health",
       "usage: ctree stack up [--data DIR] [--host 127.0.0.1] [--base-port 50051] [--services store,concept,...]\n"
       "                      [--timeout 30] [--tls-dir DIR] [--sync-full]\n"
       "  --sync-full: the store commits with synchronous=FULL (its --sync_full; docs/STORE.md).\n"
       "  --tls-dir DIR: mutual TLS with the certificates of scripts/make_certs.sh DIR (saved for later\n"
       "  commands); without it the services run plaintext (--insecure), which only loopback allows.\n"
       "  Ports: ingest base+0, concept +1, policy +2, store +3, trainer +4, gateway +5, labeler +6.\n" + common,
       {"sync-full"}, Up},
      {"stack", "down", "stop the services (SIGTERM, then SIGKILL after 10 s)",
       "usage: ctree stack down [--data DIR]\n" + common, {}, Down},
      {"stack", "status", "each service's process and health",
       "usage: ctree stack status [--data DIR]\n" + common, {}, Status},
      {"health", "", "one service's gRPC health (exit 0 only when SERVING), for container health checks",
       "usage: ctree health ADDR [--tls-dir DIR [--identity NAME]] [--timeout-ms 2000]\n"
       "  Asks grpc.health.v1.Health/Check at ADDR; prints 'ADDR SERVING' and exits 0, or exits 1.\n"
       "  --tls-dir DIR: mutual TLS with DIR/ca.pem and DIR/<identity>.pem|.key (default identity operator).\n",
       {}, Health},
  };
}

}  // namespace

CT_REGISTER_COMMANDS(StackCommands);

}  // namespace concepttree::cli
