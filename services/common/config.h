// Service configuration: a text-proto ServiceConfig file (--config) and flags on top.
//
//   ASSIGN_OR_RETURN(v1::ServiceConfig cfg, LoadServiceConfig(absl::GetFlag(FLAGS_config)));
//   ServerOptions opt = ServerOptionsFrom(cfg, "store", "127.0.0.1:50054");
//
// Default addresses: service_catalog.h (ports 50051-50057 on 127.0.0.1).
#pragma once

#include <string>

#include "absl/status/statusor.h"
#include "concepttree/v1/config.pb.h"
#include "services/common/server.h"
#include "services/common/service_catalog.h"

namespace concepttree::services {

// Empty path: an empty config (all defaults).
absl::StatusOr<v1::ServiceConfig> LoadServiceConfig(const std::string& path);

ServerOptions ServerOptionsFrom(const v1::ServiceConfig& cfg, const std::string& name,
                                const std::string& default_listen);
int ClientDeadlineMs(const v1::ServiceConfig& cfg);
// A peer's address: the flag when non-empty, else the config, else the default.
std::string PeerAddress(const std::string& flag, const std::string& configured, const std::string& fallback);

}  // namespace concepttree::services
