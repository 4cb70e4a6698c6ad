// Store: opening (migrations, the frame directory), the clock, UUIDs and tasks. The
// aggregates live in their own files: concept_sets.cc, episodes.cc, episode_import.cc,
// labels_features.cc, models.cc, decisions.cc, audit.cc, commands.cc.
#include "common/store/store.h"

#include <filesystem>
#include <utility>

#include "absl/strings/str_cat.h"
#include "absl/time/clock.h"
#include "common/store/schema.h"
#include "common/store/store_internal.h"
#include "common/util/status_macros.h"
#include "common/util/uuid.h"

namespace concepttree::store {

using internal::Prefix;
using internal::Q;

// ---------------------------------------------------------------------------------------
// Opening

Store::Store(StoreOptions options) : options_(std::move(options)) {}
Store::~Store() = default;

absl::StatusOr<std::unique_ptr<Store>> Store::Open(StoreOptions options) {
  std::unique_ptr<Store> s(new Store(std::move(options)));
  ASSIGN_OR_RETURN(s->db_, Database::Open(s->options_.database));
  const std::string& path = s->db_->options().path;
  if (s->options_.check_integrity && !s->db_->IsInMemory())
    if (absl::Status ok = s->db_->CheckIntegrity(); !ok.ok())
      return absl::FailedPreconditionError(
          absl::StrCat("store ", Q(path), " refused: ", ok.message(),
                       ". Restore it from a backup (ctree store backup --out FILE) or move it aside"));
  RETURN_IF_ERROR(Prefix(ApplyMigrations(*s->db_), absl::StrCat("store ", Q(path))));
  if (!s->db_->IsInMemory() && !s->options_.frames_in_database) {
    s->frames_dir_ = path + ".frames";
    std::error_code ec;
    std::filesystem::create_directories(s->frames_dir_, ec);
    if (ec)
      return absl::FailedPreconditionError(
          absl::StrCat("cannot create the frame directory ", Q(s->frames_dir_), ": ", ec.message()));
  }
  return s;
}

absl::Status Store::Backup(const std::string& path) {
  if (path.empty()) return absl::InvalidArgumentError("backup path is empty");
  absl::MutexLock lock(&mu_);
  return db_->BackupTo(path);
}

int64_t Store::FullSyncCommits() {
  absl::MutexLock lock(&mu_);
  return db_->full_sync_commits();
}

// ---------------------------------------------------------------------------------------
// Clock and ids

absl::Time Store::Now() const { return options_.clock ? options_.clock() : absl::Now(); }
int64_t Store::NowNs() const { return absl::ToUnixNanos(Now()); }


// ---------------------------------------------------------------------------------------
// Tasks

absl::Status Store::EnsureTask(const std::string& task) {
  ASSIGN_OR_RETURN(Statement q, db_->Prepare("INSERT OR IGNORE INTO tasks (task, created_ns) VALUES (?, ?)"));
  q.BindText(1, task);
  q.BindInt64(2, NowNs());
  return q.Run();
}

absl::StatusOr<std::vector<std::string>> Store::ListTasks() {
  absl::MutexLock lock(&mu_);
  ASSIGN_OR_RETURN(Statement q, db_->Prepare("SELECT task FROM tasks ORDER BY task"));
  return internal::FirstColumnTexts(q);
}

}  // namespace concepttree::store
