// ingest_service: camera streams in, preprocessed frames to the store.
#include "absl/flags/flag.h"
#include "absl/flags/parse.h"
#include "absl/flags/usage.h"
#include "concepttree/v1/store.grpc.pb.h"
#include "services/common/config.h"
#include "services/common/security_flags.h"
#include "services/common/rpc.h"
#include "services/ingest/ingest_service.h"

ABSL_FLAG(std::string, listen, "", "address to bind (default 127.0.0.1:50051)");
ABSL_FLAG(std::string, store, "", "store service address (default 127.0.0.1:50054)");
ABSL_FLAG(std::string, config, "", "text-proto concepttree.v1.ServiceConfig file");
ABSL_FLAG(int, deadline_ms, 0, "deadline of outgoing calls (default 10000)");
ABSL_FLAG(int, queue_depth, 0, "frames buffered before dropping (default 64)");
ABSL_FLAG(bool, persist, true, "store the frames of episodes (false: keep only the latest frame)");
ABSL_FLAG(bool, persist_untagged, false, "also store frames that belong to no episode");

int main(int argc, char** argv) {
  namespace cs = concepttree::services;
  namespace v1 = concepttree::v1;
  absl::SetProgramUsageMessage("ingest_service --listen 127.0.0.1:50051 --store 127.0.0.1:50054");
  absl::ParseCommandLine(argc, argv);
  cs::BlockTerminationSignals();
  auto cfg = cs::LoadServiceConfig(absl::GetFlag(FLAGS_config));
  if (!cfg.ok()) {
    std::fprintf(stderr, "ingest_service: %s\n", std::string(cfg.status().message()).c_str());
    return 2;
  }
  cs::ServerOptions opt = cs::ServerOptionsFrom(*cfg, "ingest", cs::kDefaultIngest);
  if (!absl::GetFlag(FLAGS_listen).empty()) opt.listen_address = absl::GetFlag(FLAGS_listen);
  const std::vector<std::string> peer_addresses = {
      cs::PeerAddress(absl::GetFlag(FLAGS_store), cfg->peers().store(), cs::kDefaultStore),
  };
  if (auto s = cs::ApplyServiceSecurity(*cfg, peer_addresses, &opt); !s.ok()) {
    std::fprintf(stderr, "ingest_service: %s\n", std::string(s.message()).c_str());
    return 2;
  }
  opt.health_names = {"concepttree.v1.IngestService"};
  const int dl = absl::GetFlag(FLAGS_deadline_ms) > 0 ? absl::GetFlag(FLAGS_deadline_ms) : cs::ClientDeadlineMs(*cfg);
  std::shared_ptr<v1::StoreService::StubInterface> store = v1::StoreService::NewStub(
      cs::MakeChannel(cs::PeerAddress(absl::GetFlag(FLAGS_store), cfg->peers().store(), cs::kDefaultStore)));
  cs::IngestOptions io;
  if (absl::GetFlag(FLAGS_queue_depth) > 0) io.queue_depth = absl::GetFlag(FLAGS_queue_depth);
  else if (cfg->ingest_queue_depth() > 0) io.queue_depth = cfg->ingest_queue_depth();
  io.persist = absl::GetFlag(FLAGS_persist);
  io.persist_untagged = absl::GetFlag(FLAGS_persist_untagged);
  cs::IngestEngine engine(io, [store, dl](const v1::Frame& f) {
    return cs::UnaryCall<v1::Frame>("store.PutFrame", dl,
                                    [&](grpc::ClientContext* c, v1::Frame* out) { return store->PutFrame(c, f, out); });
  });
  cs::IngestServiceImpl impl(&engine);
  auto host = cs::ServiceHost::BuildAndStart(opt, {&impl});
  if (!host.ok()) {
    std::fprintf(stderr, "ingest_service: %s\n", std::string(host.status().message()).c_str());
    return 1;
  }
  const int rc = (*host)->RunUntilSignal();
  engine.Stop();
  return rc;
}
