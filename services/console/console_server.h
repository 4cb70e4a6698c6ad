// The console's HTTP server: the embedded page (GET /, /console.js, /console.css) and the JSON
// API of ConsoleApi under /api/ (docs/CONSOLE.md lists the routes). Reads are GET with query
// parameters; actions are POST with a JSON body and must carry the header `X-CT-Console: 1`
// (a page from another origin cannot set it without a CORS preflight, which this server never
// grants). Requests whose Host header is not the loopback address the server listens on are
// refused (DNS rebinding). Bodies over 64 KiB are refused.
//
//   httplib::Server http;
//   ConsoleApi api(...);
//   InstallRoutes(&http, &api, "127.0.0.1", port);
//
// Thread-safety: the handlers run on httplib's worker threads; ConsoleApi is thread-safe.
#pragma once

#include <string>

#include "httplib.h"
#include "services/console/console_api.h"

namespace concepttree::console {

void InstallRoutes(httplib::Server* http, ConsoleApi* api, const std::string& host, int port);

}  // namespace concepttree::console
