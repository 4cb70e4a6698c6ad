// A JSON object as the field list LogLine takes (the object without its braces):
//
//   LogLine("gateway", LogFields({{"event", "command_sent"}, {"command_id", id}}));
#pragma once

#include <string>

#include <nlohmann/json.hpp>

namespace concepttree::services {

inline std::string LogFields(const nlohmann::json& j) {
  const std::string s = j.dump();
  return s.size() >= 2 ? s.substr(1, s.size() - 2) : "";
}

}  // namespace concepttree::services
