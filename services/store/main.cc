// store_service: the annotation store (SQLite) over gRPC. Flags map to options; nothing else.
//
//   store_service --db /var/lib/concepttree/store.db [--listen 127.0.0.1:50054] [--config FILE]
//
// Flags override the text-proto concepttree.v1.ServiceConfig given with --config.
#include <cstdio>
#include <filesystem>

#include "absl/flags/flag.h"
#include "absl/flags/parse.h"
#include "absl/flags/usage.h"
#include "absl/strings/str_cat.h"
#include "common/store/store.h"
#include "services/common/config.h"
#include "services/common/security_flags.h"
#include "services/common/server.h"
#include "services/store/store_service.h"

ABSL_FLAG(std::string, listen, "", "address to bind (default 127.0.0.1:50054)");
ABSL_FLAG(std::string, db, "", "SQLite database file (default: the config's database_path, else ./store.db); "
                               "frame images go to <db>.frames/");
ABSL_FLAG(std::string, config, "", "text-proto concepttree.v1.ServiceConfig file");
ABSL_FLAG(bool, sync_full, false, "PRAGMA synchronous = FULL and fsync'ed frame files (survives power loss)");
ABSL_FLAG(int, busy_timeout_ms, 5000, "how long a write waits for another process's lock");
ABSL_FLAG(std::string, import_root, "",
          "ImportEpisode reads only directories inside it, without symbolic links (default: the database's "
          "directory; \"/\" for anywhere)");

int main(int argc, char** argv) {
  namespace cs = concepttree::services;
  namespace st = concepttree::store;
  absl::SetProgramUsageMessage("store_service --db PATH [--listen 127.0.0.1:50054] [--config FILE]");
  absl::ParseCommandLine(argc, argv);
  cs::BlockTerminationSignals();

  auto cfg = cs::LoadServiceConfig(absl::GetFlag(FLAGS_config));
  if (!cfg.ok()) {
    std::fprintf(stderr, "store_service: %s\n", std::string(cfg.status().message()).c_str());
    return 2;
  }
  cs::ServerOptions server = cs::ServerOptionsFrom(*cfg, "store", cs::kDefaultStore);
  if (!absl::GetFlag(FLAGS_listen).empty()) server.listen_address = absl::GetFlag(FLAGS_listen);
  const std::vector<std::string> peer_addresses;  // the store calls no other service
  if (auto s = cs::ApplyServiceSecurity(*cfg, peer_addresses, &server); !s.ok()) {
    std::fprintf(stderr, "store_service: %s\n", std::string(s.message()).c_str());
    return 2;
  }
  server.health_names = {"concepttree.v1.StoreService"};

  st::StoreOptions so;
  so.database.path = !absl::GetFlag(FLAGS_db).empty()       ? absl::GetFlag(FLAGS_db)
                     : !cfg->database_path().empty()        ? cfg->database_path()
                                                            : std::string("store.db");
  so.database.busy_timeout_ms = absl::GetFlag(FLAGS_busy_timeout_ms);
  if (absl::GetFlag(FLAGS_sync_full)) so.database.synchronous = st::DatabaseOptions::Synchronous::kFull;
  auto store = st::Store::Open(so);
  if (!store.ok()) {
    std::fprintf(stderr, "store_service: %s\n", std::string(store.status().message()).c_str());
    return 1;
  }
  std::string db_json;
  for (char c : so.database.path) {
    if (c == '"' || c == '\\') db_json.push_back('\\');
    if (static_cast<unsigned char>(c) >= 0x20) db_json.push_back(c);
  }
  cs::LogLine("store", absl::StrCat("\"event\":\"opened\",\"db\":\"", db_json, "\""));

  cs::StoreServiceOptions svc;
  svc.import_root = absl::GetFlag(FLAGS_import_root);
  if (svc.import_root.empty()) {
    std::error_code ec;
    svc.import_root = std::filesystem::absolute(so.database.path, ec).parent_path().string();
    if (ec || svc.import_root.empty()) svc.import_root = ".";
  }
  cs::StoreServiceImpl impl(store->get(), svc);
  auto host = cs::ServiceHost::BuildAndStart(server, {&impl});
  if (!host.ok()) {
    std::fprintf(stderr, "store_service: %s\n", std::string(host.status().message()).c_str());
    return 1;
  }
  return (*host)->RunUntilSignal();
}
