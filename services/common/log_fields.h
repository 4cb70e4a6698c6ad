// A JSON object as the field list LogLine takes (the object without its braces):
//
//   LogLine("gateway", LogFields({{"event", "command_sent"}, {"command_id", id}}));
#pragma once

#include <string>

#include <nlohmann/json.hpp>

namespace concepttree::services {

// Invalid UTF-8 in a value (a peer's error message, a client's id) is replaced by U+FFFD,
// never thrown: a log line must not end the work it reports on.
inline std::string LogFields(const nlohmann::json& j) {
  const std::string s = j.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
  return s.size() >= 2 ? s.substr(1, s.size() - 2) : "";
}

}  // namespace concepttree::services
