// Test helper: the ConceptTree services as real subprocesses on free loopback ports.
//
//   auto stack = LocalStack::Start({"store", "concept", "policy", "trainer"});
//   ASSERT_TRUE(stack.ok()) << stack.status();
//   auto store = v1::StoreService::NewStub(MakeChannel((*stack)->Address("store")));
//
// Binaries come from $CT_BINARY_DIR/bin; each writes its log to <data>/<name>.log, which
// is printed when a service fails to become healthy. The destructor sends SIGTERM and
// waits (SIGKILL after 10 s).
// Thread-safety: not thread-safe.
#pragma once

#include <map>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "absl/status/statusor.h"

namespace concepttree::testing {

int FreeLoopbackPort();
std::string BinaryDir();
// Runs $CT_BINARY_DIR/bin/ctree with `args`; its exit code (-1 if it did not exit) and what it
// printed on stdout and stderr.
std::pair<int, std::string> RunCtree(const std::vector<std::string>& args);
// A fresh directory of certificates from scripts/make_certs.sh (the source tree from
// $CT_SOURCE_DIR) for `identities` ("name:role ..."); "" when the script fails.
std::string MakeTestCertificates(const std::string& identities);

class LocalStack {
 public:
  // Services by short name: store, concept, policy, ingest, trainer, gateway. With `tls_dir`
  // (scripts/make_certs.sh's layout) each runs mutual TLS with its own certificate, and the
  // test's health checks use this process's client security (SetClientSecurity first);
  // without it they run --insecure.
  static absl::StatusOr<std::unique_ptr<LocalStack>> Start(const std::vector<std::string>& services,
                                                           const std::string& data_dir = "",
                                                           const std::string& tls_dir = "");
  ~LocalStack();

  std::string Address(const std::string& service) const;
  const std::string& data_dir() const { return data_dir_; }
  // Whether the process of a service is still running.
  bool Running(const std::string& service) const;
  // Its process id (0 when stopped).
  int Pid(const std::string& service) const;
  std::string Log(const std::string& service) const;
  void Stop(const std::string& service);
  // SIGKILL, no grace: what a crash or `kill -9` does.
  void Kill(const std::string& service);
  // Starts a stopped or killed service again with the same arguments, data and address (its
  // peers keep theirs); UNAVAILABLE when it cannot listen there again.
  absl::Status Restart(const std::string& service);

 private:
  LocalStack() = default;
  absl::Status Launch(const std::string& service);
  std::string data_dir_;
  std::string tls_dir_;
  std::map<std::string, std::string> addresses_;
  std::map<std::string, int> pids_;
  std::vector<std::string> order_;
};

}  // namespace concepttree::testing
