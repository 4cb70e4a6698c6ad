// console_service: the operator console in the browser (docs/CONSOLE.md). Serves HTTP on a
// loopback address only (the page has no login of its own: it acts with this process's gRPC
// credentials, --tls_dir / --identity, default identity "operator"; reach it from another
// machine through an SSH tunnel).
#include <cstdio>
#include <thread>

#include "absl/flags/flag.h"
#include "absl/flags/parse.h"
#include "absl/flags/usage.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "services/common/config.h"
#include "services/common/security.h"
#include "services/common/security_flags.h"
#include "services/common/server.h"
#include "services/common/service_catalog.h"
#include "services/console/console_server.h"

ABSL_FLAG(std::string, listen, "127.0.0.1:50060", "HTTP address (loopback only); port 0 picks a free one");
ABSL_FLAG(std::string, gateway, "", "gateway address (default 127.0.0.1:50056)");
ABSL_FLAG(std::string, store, "", "store address (default 127.0.0.1:50054)");
ABSL_FLAG(std::string, policy, "", "policy service address (default 127.0.0.1:50053)");
ABSL_FLAG(int, deadline_ms, 10000, "deadline of the console's calls");

int main(int argc, char** argv) {
  namespace cs = concepttree::services;
  namespace co = concepttree::console;
  absl::SetProgramUsageMessage("console_service --listen 127.0.0.1:50060 --gateway ADDR --store ADDR --policy ADDR");
  absl::ParseCommandLine(argc, argv);
  cs::BlockTerminationSignals();
  auto fail = [](const std::string& m) {
    std::fprintf(stderr, "console_service: %s\n", m.c_str());
    return 2;
  };
  const std::string listen = absl::GetFlag(FLAGS_listen);
  const size_t colon = listen.rfind(':');
  int port = -1;
  if (colon == std::string::npos || !absl::SimpleAtoi(listen.substr(colon + 1), &port) || port < 0 || port > 65535)
    return fail(absl::StrCat("--listen '", listen, "' is not HOST:PORT"));
  const std::string host = listen.substr(0, colon);
  if (host != "127.0.0.1") return fail(absl::StrCat("--listen must be on 127.0.0.1 (the console has no login), got '", host, "'"));
  auto security = cs::ClientSecurityFromFlags("operator");
  if (!security.ok()) return fail(std::string(security.status().message()));
  cs::SetClientSecurity(*security);

  co::ConsoleApi api(cs::MakeChannel(cs::PeerAddress(absl::GetFlag(FLAGS_gateway), "", cs::kDefaultGateway)),
                     cs::MakeChannel(cs::PeerAddress(absl::GetFlag(FLAGS_store), "", cs::kDefaultStore)),
                     cs::MakeChannel(cs::PeerAddress(absl::GetFlag(FLAGS_policy), "", cs::kDefaultPolicy)),
                     absl::GetFlag(FLAGS_deadline_ms));
  httplib::Server http;
  http.new_task_queue = [] { return new httplib::ThreadPool(8); };
  if (port == 0) {
    port = http.bind_to_any_port(host);
  } else if (!http.bind_to_port(host, port)) {
    port = -1;
  }
  if (port <= 0) return fail(absl::StrCat("cannot listen on ", listen, " (address in use?)"));
  co::InstallRoutes(&http, &api, host, port);
  cs::LogLine("console", absl::StrCat("\"event\":\"listening\",\"url\":\"http://", host, ":", port, "/\""));
  std::thread server([&http] { http.listen_after_bind(); });
  cs::WaitForTerminationSignal();
  http.stop();
  server.join();
  return 0;
}
