// Store: group commit of the durable writes (decisions, commands). A write joins a queue; the
// first writer that finds no batch being committed takes the whole queue and writes it in one
// transaction, each write in its own savepoint, and commits once at synchronous = FULL. The
// writes that arrived meanwhile wait for that commit and then form the next batch, so under
// load one fsync serves many writes, and alone a write costs what it did before.
#include <vector>

#include "absl/strings/str_cat.h"
#include "common/store/store.h"
#include "common/util/status_macros.h"

namespace concepttree::store {

struct Store::QueuedWrite {
  absl::FunctionRef<absl::Status()> write;
  absl::Status status;
  bool done = false;
};

absl::Status Store::WriteDurably(absl::FunctionRef<absl::Status()> write) {
  QueuedWrite mine{write, absl::OkStatus(), false};
  queue_mu_.Lock();
  queue_.push_back(&mine);
  auto done_or_free = [&] { return mine.done || !committing_; };
  queue_mu_.Await(absl::Condition(&done_or_free));
  if (mine.done) {  // a batch before ours was committed with it
    queue_mu_.Unlock();
    return mine.status;
  }
  committing_ = true;  // ours is in the queue: this thread commits the queue as one batch
  std::vector<QueuedWrite*> batch;
  batch.swap(queue_);
  queue_mu_.Unlock();
  CommitBatch(batch);
  queue_mu_.Lock();
  for (QueuedWrite* w : batch) w->done = true;
  committing_ = false;  // the next waiter takes what queued meanwhile
  queue_mu_.Unlock();
  return mine.status;
}

void Store::CommitBatch(const std::vector<QueuedWrite*>& batch) {
  absl::MutexLock lock(&mu_);
  auto fail_all = [&](const absl::Status& why) {
    for (QueuedWrite* w : batch)
      if (w->status.ok()) w->status = why;
  };
  Transaction txn(db_.get(), Durability::kPowerLoss);
  if (absl::Status s = txn.Begin(); !s.ok()) return fail_all(s);
  for (size_t i = 0; i < batch.size(); ++i) {
    QueuedWrite* w = batch[i];
    if (absl::Status s = db_->Execute("SAVEPOINT durable_write"); !s.ok()) {
      w->status = s;
      continue;
    }
    w->status = w->write();
    if (w->status.ok()) {
      w->status = db_->Execute("RELEASE durable_write");
      continue;
    }
    if (!db_->InTransaction()) {
      // SQLite rolled the whole transaction back (e.g. a full disk): the writes before this one
      // are gone with it, and the ones after are not attempted.
      const absl::Status lost = absl::Status(
          w->status.code(), absl::StrCat("not stored: the write batched with it failed: ", w->status.message()));
      for (size_t j = 0; j < batch.size(); ++j)
        if (j != i && (j > i || batch[j]->status.ok())) batch[j]->status = lost;
      return;
    }
    (void)db_->Execute("ROLLBACK TO durable_write");
    (void)db_->Execute("RELEASE durable_write");
  }
  if (absl::Status s = txn.Commit(); !s.ok()) fail_all(s);
}

}  // namespace concepttree::store
