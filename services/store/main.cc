// store_service: the annotation store (SQLite) over gRPC. Flags map to options; nothing else.
//
//   store_service --db /var/lib/concepttree/store.db [--listen 127.0.0.1:50054] [--config FILE]
//
// Flags override the text-proto concepttree.v1.ServiceConfig given with --config.
#include <filesystem>

#include "absl/flags/flag.h"
#include "common/store/store.h"
#include "services/common/log_fields.h"
#include "services/common/service_main.h"
#include "services/store/store_service.h"

ABSL_FLAG(std::string, db, "", "SQLite database file (default: the config's database_path, else ./store.db); "
                               "frame images go to <db>.frames/");
ABSL_FLAG(bool, sync_full, false,
          "PRAGMA synchronous = FULL for every write (commands, decisions, overrides and frame files are always "
          "durable against power loss; this adds frame rows, labels, episodes, models)");
ABSL_FLAG(int, busy_timeout_ms, 5000, "how long a write waits for another process's lock");
ABSL_FLAG(int64_t, max_db_mb, 0,
          "cap on the database file in MiB: a write beyond it fails with RESOURCE_EXHAUSTED, as on a full "
          "disk (0: no cap; frame image files beside it do not count)");
ABSL_FLAG(std::string, import_root, "",
          "ImportEpisode reads only directories inside it, without symbolic links (default: the database's "
          "directory; \"/\" for anywhere)");

int main(int argc, char** argv) {
  namespace cs = concepttree::services;
  namespace st = concepttree::store;
  namespace v1 = concepttree::v1;
  cs::ServiceMain m(argc, argv, "store", "--db PATH [--sync_full] [--import_root DIR]");
  const v1::ServiceConfig& cfg = m.config();

  st::StoreOptions so;
  so.database.path = !absl::GetFlag(FLAGS_db).empty()       ? absl::GetFlag(FLAGS_db)
                     : !cfg.database_path().empty()         ? cfg.database_path()
                                                            : std::string("store.db");
  so.database.busy_timeout_ms = absl::GetFlag(FLAGS_busy_timeout_ms);
  if (absl::GetFlag(FLAGS_sync_full)) so.database.synchronous = st::DatabaseOptions::Synchronous::kFull;
  if (absl::GetFlag(FLAGS_max_db_mb) < 0) m.Exit(absl::InvalidArgumentError("--max_db_mb must be >= 0"), 2);
  so.database.max_bytes = absl::GetFlag(FLAGS_max_db_mb) << 20;
  auto store = st::Store::Open(so);
  if (!store.ok()) m.Exit(store.status(), 1);
  cs::LogLine("store", cs::LogFields({{"event", "opened"}, {"db", so.database.path}}));

  cs::StoreServiceOptions svc;
  svc.import_root = absl::GetFlag(FLAGS_import_root);
  if (svc.import_root.empty()) {
    std::error_code ec;
    svc.import_root = std::filesystem::absolute(so.database.path, ec).parent_path().string();
    if (ec || svc.import_root.empty()) svc.import_root = ".";
  }
  cs::StoreServiceImpl impl(store->get(), svc);
  return m.Serve({&impl});
}
