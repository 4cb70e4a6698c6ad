// Every service binary, started as its own process: grpc.health.v1 answers SERVING for the
// server and for its service name, server reflection lists the service and serves the
// descriptors of its file (a client such as a generic gRPC tool can discover every RPC), an
// unknown symbol is a NOT_FOUND reflection error, and SIGTERM shuts the process down
// gracefully (exit code 0).
//
// This binary must not link gRPC's reflection library (it defines the same messages as the
// client-side proto used here), so it starts the processes itself instead of using LocalStack.
#include <fcntl.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <map>
#include <string>
#include <thread>
#include <vector>

#include <google/protobuf/descriptor.pb.h>
#include <grpcpp/grpcpp.h>

#include "gmock/gmock.h"
#include "grpc/health/v1/health.grpc.pb.h"
#include "grpc/reflection/v1alpha/reflection.grpc.pb.h"
#include "gtest/gtest.h"
#include "services/common/service_catalog.h"
#include "tests/services/service_process.h"

namespace {

using ::testing::Contains;
using ::testing::HasSubstr;
namespace refl = grpc::reflection::v1alpha;

std::string Bin(const std::string& name) {
  const char* b = std::getenv("CT_BINARY_DIR");
  return std::string(b ? b : ".") + "/bin/" + name;
}

std::shared_ptr<grpc::Channel> Channel(const std::string& addr) {
  return grpc::CreateChannel(addr, grpc::InsecureChannelCredentials());
}

grpc::health::v1::HealthCheckResponse::ServingStatus Health(const std::string& addr, const std::string& service) {
  auto stub = grpc::health::v1::Health::NewStub(Channel(addr));
  grpc::ClientContext ctx;
  ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::milliseconds(500));
  grpc::health::v1::HealthCheckRequest req;
  req.set_service(service);
  grpc::health::v1::HealthCheckResponse resp;
  if (!stub->Check(&ctx, req, &resp).ok()) return grpc::health::v1::HealthCheckResponse::UNKNOWN;
  return resp.status();
}

struct Proc {
  pid_t pid = 0;
  std::string address, log;
};

class Services : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    char tmpl[] = "/tmp/ct_reflection_XXXXXX";
    ASSERT_NE(mkdtemp(tmpl), nullptr);
    dir_ = new std::string(tmpl);
    procs_ = new std::map<std::string, Proc>;
    // Each binds port 0 and its log names the port; dependents start after what they need.
    for (const char* name : {"store", "concept", "policy", "ingest", "trainer", "gateway"}) Start(name);
  }
  static void TearDownTestSuite() {
    for (auto& [name, p] : *procs_)
      if (p.pid > 0) {
        kill(p.pid, SIGKILL);
        waitpid(p.pid, nullptr, 0);
      }
    std::error_code ec;
    std::filesystem::remove_all(*dir_, ec);
    delete procs_;
    delete dir_;
  }

  static void Start(const std::string& name) {
    Proc& p = (*procs_)[name];
    auto addr = [](const char* n) { return (*procs_)[n].address; };
    std::vector<std::string> args = {Bin(name + "_service"), "--listen", "127.0.0.1:0", "--insecure"};
    const auto peers = concepttree::services::PeerArguments(name, [&](const std::string& peer) { return addr(peer.c_str()); });
    args.insert(args.end(), peers.begin(), peers.end());
    if (name == "store") args.insert(args.end(), {"--db", *dir_ + "/store.db"});
    if (name == "gateway") args.insert(args.end(), {"--estop_state", *dir_ + "/estop.json"});
    p.log = *dir_ + "/" + name + ".log";
    p.pid = concepttree::testing::SpawnWithLog(args, p.log);
    const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(30);
    while (p.address.empty() || Health(p.address, "") != grpc::health::v1::HealthCheckResponse::SERVING) {
      ASSERT_LT(std::chrono::steady_clock::now(), until) << name << " did not become healthy (log " << p.log << ")";
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
      if (p.address.empty()) p.address = concepttree::testing::ListeningAddressInLog(p.log);
    }
  }

  // One reflection request on a fresh stream.
  static refl::ServerReflectionResponse Ask(const std::string& addr, const refl::ServerReflectionRequest& req) {
    auto stub = refl::ServerReflection::NewStub(Channel(addr));
    grpc::ClientContext ctx;
    ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(5));
    auto stream = stub->ServerReflectionInfo(&ctx);
    refl::ServerReflectionResponse resp;
    EXPECT_TRUE(stream->Write(req));
    stream->WritesDone();
    EXPECT_TRUE(stream->Read(&resp));
    refl::ServerReflectionResponse rest;
    while (stream->Read(&rest)) {
    }
    EXPECT_TRUE(stream->Finish().ok());
    return resp;
  }

  static std::string* dir_;
  static std::map<std::string, Proc>* procs_;
};
std::string* Services::dir_ = nullptr;
std::map<std::string, Proc>* Services::procs_ = nullptr;

const std::map<std::string, std::pair<std::string, std::string>> kServices = {
    {"store", {"concepttree.v1.StoreService", "concepttree/v1/store.proto"}},
    {"concept", {"concepttree.v1.ConceptService", "concepttree/v1/concept.proto"}},
    {"policy", {"concepttree.v1.PolicyService", "concepttree/v1/policy.proto"}},
    {"ingest", {"concepttree.v1.IngestService", "concepttree/v1/ingest.proto"}},
    {"trainer", {"concepttree.v1.TrainerService", "concepttree/v1/trainer.proto"}},
    {"gateway", {"concepttree.v1.GatewayService", "concepttree/v1/gateway.proto"}},
};

TEST_F(Services, HealthAndReflectionDescribeEveryService) {
  for (const auto& [name, svc] : kServices) {
    const std::string& addr = (*procs_)[name].address;
    EXPECT_EQ(Health(addr, svc.first), grpc::health::v1::HealthCheckResponse::SERVING) << name;

    refl::ServerReflectionRequest list;
    list.set_list_services("");
    const refl::ServerReflectionResponse listed = Ask(addr, list);
    std::vector<std::string> names;
    for (const auto& s : listed.list_services_response().service()) names.push_back(s.name());
    EXPECT_THAT(names, Contains(svc.first)) << name;
    EXPECT_THAT(names, Contains("grpc.health.v1.Health")) << name;

    refl::ServerReflectionRequest sym;
    sym.set_file_containing_symbol(svc.first);
    const refl::ServerReflectionResponse files = Ask(addr, sym);
    ASSERT_GT(files.file_descriptor_response().file_descriptor_proto_size(), 0) << name;
    bool found = false;
    for (const std::string& bytes : files.file_descriptor_response().file_descriptor_proto()) {
      google::protobuf::FileDescriptorProto fd;
      ASSERT_TRUE(fd.ParseFromString(bytes)) << name;
      if (fd.name() != svc.second) continue;
      for (const auto& s : fd.service())
        if ("concepttree.v1." + s.name() == svc.first) {
          found = true;
          EXPECT_GT(s.method_size(), 0) << name;
        }
    }
    EXPECT_TRUE(found) << name << ": the descriptor of " << svc.second << " with the service";

    refl::ServerReflectionRequest unknown;
    unknown.set_file_containing_symbol("concepttree.v1.NoSuchService");
    const refl::ServerReflectionResponse err = Ask(addr, unknown);
    EXPECT_EQ(err.error_response().error_code(), static_cast<int>(grpc::StatusCode::NOT_FOUND)) << name;
  }
}

TEST_F(Services, SigtermShutsEveryServiceDownGracefully) {
  // Reverse start order: dependants first.
  for (const char* name : {"gateway", "trainer", "ingest", "policy", "concept", "store"}) {
    Proc& p = (*procs_)[name];
    ASSERT_GT(p.pid, 0);
    kill(p.pid, SIGTERM);
    int status = 0;
    pid_t done = 0;
    const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(15);
    while ((done = waitpid(p.pid, &status, WNOHANG)) == 0 && std::chrono::steady_clock::now() < until)
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    ASSERT_EQ(done, p.pid) << name << " did not exit within 15 s of SIGTERM";
    p.pid = 0;
    EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << name << " exit status " << status;
  }
}

}  // namespace
