// A service binary as a test's subprocess: SpawnWithLog starts it with stdout and stderr
// appended to a log file, and ListeningAddressInLog gives the address it actually bound when
// started with `--listen 127.0.0.1:0`, read from
// the `"event":"listening"` line it writes to its log (services/common/server.cc). Binding
// port 0 lets the kernel pick the port at bind time, so two tests running side by side can
// never be handed the same port (picking a free port first and passing it on is a race: the
// port can be taken between the pick and the service's bind).
// Header-only so that the reflection test, which links no service library, can use it.
#pragma once

#include <fcntl.h>
#include <signal.h>
#include <sys/types.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstddef>
#include <fstream>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

namespace concepttree::testing {

// "" until the log holds the listening line (after its first `skip_bytes` bytes: what an
// earlier run of the service appended).
inline std::string ListeningAddressInLog(const std::string& log_path, size_t skip_bytes = 0) {
  std::ifstream in(log_path);
  in.seekg(static_cast<std::streamoff>(skip_bytes));
  std::string line;
  const std::string event = "\"event\":\"listening\",\"address\":\"";
  while (std::getline(in, line)) {
    const size_t at = line.find(event);
    if (at == std::string::npos) continue;
    const size_t begin = at + event.size();
    const size_t end = line.find('"', begin);
    if (end != std::string::npos) return line.substr(begin, end - begin);
  }
  return "";
}

// Forks and execs args[0] with `args`; its stdout and stderr go to the end of `log`. The pid
// (the child exits 127 when args[0] cannot be run).
inline pid_t SpawnWithLog(std::vector<std::string> args, const std::string& log) {
  const pid_t pid = fork();
  if (pid == 0) {
    const int fd = open(log.c_str(), O_WRONLY | O_CREAT | O_APPEND, 0644);
    dup2(fd, 1);
    dup2(fd, 2);
    std::vector<char*> argv;
    for (auto& a : args) argv.push_back(a.data());
    argv.push_back(nullptr);
    execv(argv[0], argv.data());
    _exit(127);
  }
  return pid;
}

// A service started with `--listen 127.0.0.1:0` among `args`, its log, and the address it bound
// ("" when it wrote no listening line within 10 s). The destructor sends SIGTERM and waits.
struct SpawnedService {
  SpawnedService(std::vector<std::string> args, std::string log_path) : log(std::move(log_path)) {
    pid = SpawnWithLog(std::move(args), log);
    for (int i = 0; i < 100 && address.empty(); ++i) {
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
      address = ListeningAddressInLog(log);
    }
  }
  ~SpawnedService() {
    if (pid > 0) {
      kill(pid, SIGTERM);
      waitpid(pid, nullptr, 0);
    }
  }
  SpawnedService(const SpawnedService&) = delete;
  SpawnedService& operator=(const SpawnedService&) = delete;
  bool Alive() const { return pid > 0 && kill(pid, 0) == 0; }

  pid_t pid = 0;
  std::string log;
  std::string address;
};

}  // namespace concepttree::testing
