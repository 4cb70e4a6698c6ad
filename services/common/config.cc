#include "services/common/config.h"

#include <google/protobuf/text_format.h>

#include "absl/strings/str_cat.h"
#include "common/util/csv.h"

namespace concepttree::services {

absl::StatusOr<v1::ServiceConfig> LoadServiceConfig(const std::string& path) {
  v1::ServiceConfig cfg;
  if (path.empty()) return cfg;
  auto text = util::ReadFile(path);
  if (!text.ok()) return text.status();
  if (!google::protobuf::TextFormat::ParseFromString(*text, &cfg))
    return absl::InvalidArgumentError(absl::StrCat(path, ": not a valid concepttree.v1.ServiceConfig text proto"));
  return cfg;
}

ServerOptions ServerOptionsFrom(const v1::ServiceConfig& cfg, const std::string& name,
                                const std::string& default_listen) {
  ServerOptions o;
  o.name = name;
  const auto& s = cfg.server();
  o.listen_address = s.listen_address().empty() ? default_listen : s.listen_address();
  if (s.max_message_bytes() > 0) o.max_message_bytes = s.max_message_bytes();
  if (s.keepalive_time_ms() > 0) o.keepalive_time_ms = s.keepalive_time_ms();
  if (s.keepalive_timeout_ms() > 0) o.keepalive_timeout_ms = s.keepalive_timeout_ms();
  if (s.shutdown_grace_ms() > 0) o.shutdown_grace_ms = s.shutdown_grace_ms();
  return o;
}

int ClientDeadlineMs(const v1::ServiceConfig& cfg) {
  return cfg.server().client_deadline_ms() > 0 ? cfg.server().client_deadline_ms() : 10000;
}

std::string PeerAddress(const std::string& flag, const std::string& configured, const std::string& fallback) {
  if (!flag.empty()) return flag;
  if (!configured.empty()) return configured;
  return fallback;
}

}  // namespace concepttree::services
