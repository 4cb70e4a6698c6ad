// The address a service binary started with `--listen 127.0.0.1:0` actually bound, read from
// the `"event":"listening"` line it writes to its log (services/common/server.cc). Binding
// port 0 lets the kernel pick the port at bind time, so two tests running side by side can
// never be handed the same port (picking a free port first and passing it on is a race: the
// port can be taken between the pick and the service's bind).
// Header-only so that the reflection test, which links no service library, can use it.
#pragma once

#include <cstddef>
#include <fstream>
#include <sstream>
#include <string>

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

}  // namespace concepttree::testing
