// ingest_service: camera streams in, preprocessed frames to the store.
#include "absl/flags/flag.h"
#include "concepttree/v1/store.grpc.pb.h"
#include "services/common/rpc.h"
#include "services/common/service_main.h"
#include "services/ingest/ingest_service.h"

ABSL_FLAG(int, queue_depth, 0, "frames buffered before dropping (default: the config's, else 64)");
ABSL_FLAG(bool, persist, true, "store the frames of episodes (false: keep only the latest frame)");
ABSL_FLAG(bool, persist_untagged, false, "also store frames that belong to no episode");

int main(int argc, char** argv) {
  namespace cs = concepttree::services;
  namespace v1 = concepttree::v1;
  cs::ServiceMain m(argc, argv, "ingest", "[--queue_depth N] [--persist=false] [--persist_untagged]");
  std::shared_ptr<v1::StoreService::StubInterface> store = v1::StoreService::NewStub(m.Channel("store"));
  cs::IngestOptions io;
  if (absl::GetFlag(FLAGS_queue_depth) > 0) {
    io.queue_depth = absl::GetFlag(FLAGS_queue_depth);
  } else if (m.config().ingest_queue_depth() > 0) {
    io.queue_depth = m.config().ingest_queue_depth();
  }
  io.persist = absl::GetFlag(FLAGS_persist);
  io.persist_untagged = absl::GetFlag(FLAGS_persist_untagged);
  const int dl = m.deadline_ms();
  cs::IngestEngine engine(io, [store, dl](const v1::Frame& f) -> absl::StatusOr<v1::Frame> {
    v1::PutFrameRequest req;
    *req.mutable_frame() = f;
    auto r = cs::Call("store.PutFrame", dl, *store, &v1::StoreService::StubInterface::PutFrame, req);
    if (!r.ok()) return r.status();
    return r->frame();
  });
  cs::IngestServiceImpl impl(&engine);
  const int rc = m.Serve({&impl});
  engine.Stop();
  return rc;
}
