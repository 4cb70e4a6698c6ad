#include "services/gateway/gateway_options.h"

namespace concepttree::services {
namespace {

std::string Trim(const std::string& s) {
  size_t a = 0, b = s.size();
  while (a < b && (s[a] == ' ' || s[a] == '\t')) ++a;
  while (b > a && (s[b - 1] == ' ' || s[b - 1] == '\t')) --b;
  return s.substr(a, b - a);
}

}  // namespace

std::vector<std::string> SkillArguments(const std::string& skill) {
  std::vector<std::string> args;
  const size_t open = skill.find('(');
  const size_t close = skill.rfind(')');
  if (open == std::string::npos || close == std::string::npos || close <= open) return args;
  const std::string inner = skill.substr(open + 1, close - open - 1);
  size_t start = 0;
  while (start <= inner.size()) {
    const size_t comma = inner.find(',', start);
    const std::string a = Trim(inner.substr(start, comma == std::string::npos ? std::string::npos : comma - start));
    if (!a.empty()) args.push_back(a);
    if (comma == std::string::npos) break;
    start = comma + 1;
  }
  return args;
}

bool IsFinalState(v1::CommandState s) {
  return s == v1::COMMAND_STATE_SUCCEEDED || s == v1::COMMAND_STATE_ABORTED || s == v1::COMMAND_STATE_CANCELED ||
         s == v1::COMMAND_STATE_REJECTED;
}

std::string ModeName(v1::EpisodeMode mode) {
  switch (mode) {
    case v1::EPISODE_MODE_EVALUATION: return "evaluation";
    case v1::EPISODE_MODE_SUPERVISED: return "supervised";
    case v1::EPISODE_MODE_RECORD: return "record";
    default: return "autonomous";
  }
}

std::string StateWord(v1::CommandState s) {
  switch (s) {
    case v1::COMMAND_STATE_PENDING: return "pending";
    case v1::COMMAND_STATE_SENT: return "sent";
    case v1::COMMAND_STATE_ACCEPTED: return "accepted";
    case v1::COMMAND_STATE_EXECUTING: return "executing";
    case v1::COMMAND_STATE_SUCCEEDED: return "succeeded";
    case v1::COMMAND_STATE_ABORTED: return "aborted";
    case v1::COMMAND_STATE_CANCELED: return "canceled";
    case v1::COMMAND_STATE_REJECTED: return "rejected";
    default: return "unspecified";
  }
}

}  // namespace concepttree::services
