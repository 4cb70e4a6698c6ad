// Authentication and roles (issue 10): mutual TLS with scripts/make_certs.sh's
// certificates and the per-RPC role check of services/common/access_policy.h.
//
// * The access table covers every RPC of every ConceptTree service in the
// protos.
// * Every RPC, through a TLS server that answers any method: without a
// certificate
//   UNAUTHENTICATED, with each role the table does not allow PERMISSION_DENIED,
//   and in both cases the handler never runs; each allowed role reaches it.
// * The real store over TLS: a viewer's write and an anonymous one change
// nothing; an
//   operator's goes through; a certificate from another CA and a plaintext
//   client do not get a connection.
// * The service binaries refuse to start without certificates unless
// --insecure, and refuse
//   --insecure on a non-loopback address.
#include <google/protobuf/descriptor.h>
#include <grpcpp/generic/async_generic_service.h>
#include <grpcpp/generic/generic_stub.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <future>
#include <iterator>

#include "common/store/store.h"
#include "common/util/csv.h"
#include "concepttree/v1/concept.grpc.pb.h"
#include "concepttree/v1/gateway.grpc.pb.h"
#include "concepttree/v1/ingest.grpc.pb.h"
#include "concepttree/v1/labeler.grpc.pb.h"
#include "concepttree/v1/policy.grpc.pb.h"
#include "concepttree/v1/store.grpc.pb.h"
#include "concepttree/v1/trainer.grpc.pb.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "services/common/security.h"
#include "services/common/server.h"
#include "services/store/store_service.h"
#include "tests/services/local_stack.h"
#include "tests/services/service_process.h"

namespace concepttree::services {
namespace {

using ::testing::HasSubstr;

// Fails the test when scripts/make_certs.sh cannot make them.
std::string MakeCerts(const std::string &identities) {
  std::string dir = testing::MakeTestCertificates(identities);
  EXPECT_FALSE(dir.empty()) << "scripts/make_certs.sh failed for " << identities;
  return dir;
}

// Made once per test binary, removed at exit.
struct CertificateDirs {
  CertificateDirs()
      : dir(MakeCerts("store:service operator:operator viewer:viewer "
                      "panda-1:controller labeler:service")),
        // A second CA whose "operator" nobody here trusts.
        foreign(MakeCerts("operator:operator")) {}
  ~CertificateDirs() {
    std::filesystem::remove_all(dir);
    std::filesystem::remove_all(foreign);
  }
  std::string dir;
  std::string foreign;
};

const CertificateDirs &Certs() {
  static const CertificateDirs c;
  return c;
}

Security Load(const std::string &dir, const std::string &identity) {
  auto s = LoadTlsDir(dir, identity);
  EXPECT_TRUE(s.ok()) << s.status();
  return s.ok() ? *s : Security{};
}

// Every method of every service in the seven service protos (a message of each file names it,
// which also links the file's descriptors into this binary).
std::vector<std::string> ProtoMethods() {
  std::vector<std::string> out;
  for (const google::protobuf::FileDescriptor* file :
       {v1::RunEpisodeRequest::descriptor()->file(), v1::GetLatestFrameRequest::descriptor()->file(),
        v1::InferRequest::descriptor()->file(), v1::PredictRequest::descriptor()->file(),
        v1::ListConceptSetsRequest::descriptor()->file(), v1::StartTrainingRequest::descriptor()->file(),
        v1::StartLabelingRequest::descriptor()->file()}) {
    EXPECT_EQ(file->service_count(), 1) << file->name();
    for (int s = 0; s < file->service_count(); ++s) {
      const auto* d = file->service(s);
      for (int i = 0; i < d->method_count(); ++i) out.push_back("/" + d->full_name() + "/" + d->method(i)->name());
    }
  }
  return out;
}

TEST(AccessPolicy, CoversEveryRpcOfEveryServiceAndNothingElse) {
  std::vector<std::string> protos = ProtoMethods();
  std::vector<std::string> table = MethodsInAccessTable();
  std::sort(protos.begin(), protos.end());
  EXPECT_GT(protos.size(), 60u);
  EXPECT_EQ(protos, table);
  EXPECT_EQ(AccessFor("/concepttree.v1.StoreService/DropEverything").access, Access::kUnknownMethod);
  EXPECT_EQ(AccessFor("/grpc.health.v1.Health/Check").access, Access::kOpen);
}

TEST(AccessPolicy, IdentityComesFromTheSubjectsOuAndCn) {
  auto id = IdentityFromSubject("CN=alice,OU=operator,O=ConceptTree");
  ASSERT_TRUE(id.ok()) << id.status();
  EXPECT_EQ(id->role, Role::kOperator);
  EXPECT_EQ(id->name, "alice");
  EXPECT_THAT(std::string(IdentityFromSubject("CN=alice,O=ConceptTree").status().message()), HasSubstr("no OU"));
  EXPECT_THAT(std::string(IdentityFromSubject("CN=alice,OU=admin").status().message()), HasSubstr("'admin'"));
  EXPECT_THAT(std::string(IdentityFromSubject("CN=a\\nb,OU=viewer").status().message()), HasSubstr("CN"));
}

TEST(AccessPolicy, InsecureIsOnlyForLoopback) {
  EXPECT_TRUE(IsLoopbackAddress("127.0.0.1:50054"));
  EXPECT_TRUE(IsLoopbackAddress("localhost:1"));
  EXPECT_TRUE(IsLoopbackAddress("[::1]:2"));
  EXPECT_TRUE(IsLoopbackAddress("unix:/tmp/s"));
  EXPECT_FALSE(IsLoopbackAddress("0.0.0.0:50054"));
  EXPECT_FALSE(IsLoopbackAddress("store:50054"));
  EXPECT_FALSE(IsLoopbackAddress("[::]:50054"));
  EXPECT_TRUE(CheckInsecureAllowed({"127.0.0.1:1", "localhost:2"}).ok());
  EXPECT_THAT(std::string(CheckInsecureAllowed({"127.0.0.1:1", "10.0.0.5:2"}).message()), HasSubstr("10.0.0.5:2"));
}

// Answers any method with an empty message and counts the calls that reached
// it.
class AnyMethod final : public grpc::CallbackGenericService {
 public:
  grpc::ServerGenericBidiReactor *CreateReactor(grpc::GenericCallbackServerContext *) override {
    ++calls;
    class Reply final : public grpc::ServerGenericBidiReactor {
     public:
      Reply() { Finish(grpc::Status::OK); }
      void OnDone() override { delete this; }
    };
    return new Reply;
  }
  std::atomic<int> calls{0};
};

grpc::Status CallRaw(const std::shared_ptr<grpc::Channel> &ch, const std::string &method) {
  grpc::GenericStub stub(ch);
  grpc::ClientContext ctx;
  SetDeadline(&ctx, 5000);
  grpc::Slice empty("");
  grpc::ByteBuffer request(&empty, 1), response;  // an empty message: the handler never parses it
  std::promise<grpc::Status> done;
  stub.UnaryCall(&ctx, method, grpc::StubOptions(), &request, &response,
                 [&done](grpc::Status s) { done.set_value(std::move(s)); });
  return done.get_future().get();
}

TEST(Auth, EveryRpcChecksTheCallersRoleBeforeItsHandler) {
  AnyMethod any;
  grpc::ServerBuilder b;
  int port = 0;
  b.AddListeningPort("127.0.0.1:0", ServerCredentialsFor(Load(Certs().dir, "store"), "test"), &port);
  b.RegisterCallbackGenericService(&any);
  auto server = b.BuildAndStart();
  ASSERT_NE(server, nullptr);
  const std::string addr = "127.0.0.1:" + std::to_string(port);

  // No client certificate: a TLS channel that verifies the server but presents
  // nothing.
  Security anonymous = Load(Certs().dir, "viewer");
  anonymous.tls->cert_pem.clear();
  anonymous.tls->key_pem.clear();
  std::map<Role, std::shared_ptr<grpc::Channel>> as;
  as[Role::kViewer] = MakeChannel(addr, Load(Certs().dir, "viewer"));
  as[Role::kOperator] = MakeChannel(addr, Load(Certs().dir, "operator"));
  as[Role::kController] = MakeChannel(addr, Load(Certs().dir, "panda-1"));
  as[Role::kService] = MakeChannel(addr, Load(Certs().dir, "labeler"));
  auto nobody = MakeChannel(addr, anonymous);

  int denied = 0, allowed = 0;
  for (const std::string &method : ProtoMethods()) {
    const int before = any.calls.load();
    const grpc::Status s = CallRaw(nobody, method);
    EXPECT_EQ(s.error_code(), grpc::StatusCode::UNAUTHENTICATED) << method << ": " << s.error_message();
    EXPECT_THAT(s.error_message(), HasSubstr("no client certificate"));
    EXPECT_EQ(any.calls.load(), before) << method << " ran without a credential";
    const MethodAccess access = AccessFor(method);
    for (const auto &[role, channel] : as) {
      const int n = any.calls.load();
      const grpc::Status r = CallRaw(channel, method);
      if (RoleMayCall(access, role)) {
        EXPECT_TRUE(r.ok()) << method << " as " << RoleName(role) << ": " << r.error_message();
        EXPECT_EQ(any.calls.load(), n + 1);
        ++allowed;
      } else {
        EXPECT_EQ(r.error_code(), grpc::StatusCode::PERMISSION_DENIED) << method << " as " << RoleName(role);
        EXPECT_THAT(r.error_message(), HasSubstr(std::string("role ") + std::string(RoleName(role))));
        EXPECT_EQ(any.calls.load(), n) << method << " ran for " << RoleName(role);
        ++denied;
      }
    }
  }
  EXPECT_GT(denied, 100);
  EXPECT_GT(allowed, 100);
  // Health is open to anyone (probes), reflection to any verified peer.
  EXPECT_TRUE(CallRaw(nobody, "/grpc.health.v1.Health/Check").ok());
  EXPECT_EQ(CallRaw(nobody, "/grpc.reflection.v1alpha.ServerReflection/ServerReflectionInfo").error_code(),
            grpc::StatusCode::UNAUTHENTICATED);
  EXPECT_TRUE(CallRaw(as[Role::kViewer], "/grpc.reflection.v1alpha.ServerReflection/ServerReflectionInfo").ok());
  // A method outside the table is refused for every role.
  EXPECT_EQ(CallRaw(as[Role::kOperator], "/concepttree.v1.StoreService/DropEverything").error_code(),
            grpc::StatusCode::PERMISSION_DENIED);
  server->Shutdown();
}

class TlsStore : public ::testing::Test {
 protected:
  void SetUp() override {
    char tmpl[] = "/tmp/ct_auth_store_XXXXXX";
    ASSERT_NE(mkdtemp(tmpl), nullptr);
    dir_ = tmpl;
    store::StoreOptions so;
    so.database.path = dir_ + "/store.db";
    auto s = store::Store::Open(so);
    ASSERT_TRUE(s.ok()) << s.status();
    store_ = std::move(*s);
    impl_ = std::make_unique<StoreServiceImpl>(store_.get(), StoreServiceOptions{});
    ServerOptions opt;
    opt.name = "store";
    opt.log_requests = false;
    opt.security = Load(Certs().dir, "store");
    auto host = ServiceHost::BuildAndStart(opt, {impl_.get()});
    ASSERT_TRUE(host.ok()) << host.status();
    host_ = std::move(*host);
  }
  void TearDown() override {
    host_.reset();
    std::filesystem::remove_all(dir_);
  }
  std::unique_ptr<v1::StoreService::Stub> Stub(const Security &s) {
    return v1::StoreService::NewStub(MakeChannel(host_->address(), s));
  }
  static v1::PutConceptSetRequest ConceptSet() {
    v1::PutConceptSetRequest r;
    r.mutable_concept_set()->set_task("heat-bread");
    r.mutable_concept_set()->add_concepts()->set_name("door_open");
    return r;
  }
  int StoredSets() {
    v1::ListConceptSetsRequest q;
    q.set_task("heat-bread");
    v1::ListConceptSetsResponse out;
    grpc::ClientContext ctx;
    EXPECT_TRUE(Stub(Load(Certs().dir, "viewer"))->ListConceptSets(&ctx, q, &out).ok());
    return out.concept_sets_size();
  }

  std::string dir_;
  std::unique_ptr<store::Store> store_;
  std::unique_ptr<StoreServiceImpl> impl_;
  std::unique_ptr<ServiceHost> host_;
};

TEST_F(TlsStore, OnlyAnOperatorOrServiceWritesAndStrangersDoNotConnect) {
  v1::PutConceptSetResponse out;
  Security anonymous = Load(Certs().dir, "viewer");
  anonymous.tls->cert_pem.clear();
  anonymous.tls->key_pem.clear();
  {
    grpc::ClientContext ctx;
    EXPECT_EQ(Stub(anonymous)->PutConceptSet(&ctx, ConceptSet(), &out).error_code(), grpc::StatusCode::UNAUTHENTICATED);
  }
  {
    grpc::ClientContext ctx;
    const grpc::Status s = Stub(Load(Certs().dir, "viewer"))->PutConceptSet(&ctx, ConceptSet(), &out);
    EXPECT_EQ(s.error_code(), grpc::StatusCode::PERMISSION_DENIED);
    EXPECT_THAT(s.error_message(), HasSubstr("role viewer (viewer) may not call "
                                             "/concepttree.v1.StoreService/PutConceptSet"));
  }
  {
    grpc::ClientContext ctx;
    EXPECT_EQ(Stub(Load(Certs().dir, "panda-1"))->PutConceptSet(&ctx, ConceptSet(), &out).error_code(),
              grpc::StatusCode::PERMISSION_DENIED);
  }
  for (const Security &stranger : {Load(Certs().foreign, "operator"), Security{}}) {
    grpc::ClientContext ctx;
    SetDeadline(&ctx, 3000);
    EXPECT_EQ(Stub(stranger)->PutConceptSet(&ctx, ConceptSet(), &out).error_code(), grpc::StatusCode::UNAVAILABLE);
  }
  EXPECT_EQ(StoredSets(), 0) << "a refused call changed the store";
  {
    grpc::ClientContext ctx;
    ASSERT_TRUE(Stub(Load(Certs().dir, "operator"))->PutConceptSet(&ctx, ConceptSet(), &out).ok());
  }
  EXPECT_EQ(StoredSets(), 1);
}

// Exit status and output of a service binary that is expected to refuse to
// start.
std::pair<int, std::string> RunToExit(const std::vector<std::string> &args) {
  char tmpl[] = "/tmp/ct_auth_log_XXXXXX";
  const int fd = mkstemp(tmpl);
  close(fd);
  const pid_t pid = testing::SpawnWithLog(args, tmpl);
  int status = 0;
  // A binary that does not refuse would serve forever: give it 10 s, then stop
  // it.
  for (int i = 0; i < 200 && waitpid(pid, &status, WNOHANG) == 0; ++i) usleep(50000);
  if (waitpid(pid, &status, WNOHANG) == 0) {
    kill(pid, SIGKILL);
    waitpid(pid, &status, 0);
    status = -1;
  }
  std::ifstream in(tmpl);
  std::string log((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  std::remove(tmpl);
  return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, log};
}

TEST(ServiceBinaries, RefuseToStartWithoutCertificatesUnlessInsecureOnLoopback) {
  const std::string bin = testing::BinaryDir() + "/store_service";
  ASSERT_TRUE(std::filesystem::exists(bin)) << bin;
  char tmpl[] = "/tmp/ct_auth_bin_XXXXXX";
  ASSERT_NE(mkdtemp(tmpl), nullptr);
  const std::string db = std::string(tmpl) + "/store.db";
  auto [code, log] = RunToExit({bin, "--listen", "127.0.0.1:0", "--db", db});
  EXPECT_EQ(code, 2);
  EXPECT_THAT(log, HasSubstr("no TLS certificates"));
  std::tie(code, log) = RunToExit({bin, "--listen", "0.0.0.0:0", "--db", db, "--insecure"});
  EXPECT_EQ(code, 2);
  EXPECT_THAT(log, HasSubstr("0.0.0.0:0 is not a loopback address"));
  std::tie(code, log) = RunToExit({bin, "--listen", "127.0.0.1:0", "--db", db, "--tls_dir", tmpl});
  EXPECT_EQ(code, 2);
  EXPECT_THAT(log, HasSubstr("ca.pem"));
  EXPECT_FALSE(std::filesystem::exists(db)) << "a refusing store must not create its database";
  std::filesystem::remove_all(tmpl);
}

// ServiceMain: a flag naming a peer the service does not call is refused, and so is a
// config file that does not parse, each with the reason and exit status 2.
TEST(ServiceBinaries, RefuseAPeerFlagTheyDoNotUseAndAnUnreadableConfig) {
  const std::string bin = testing::BinaryDir() + "/store_service";
  ASSERT_TRUE(std::filesystem::exists(bin)) << bin;
  char tmpl[] = "/tmp/ct_auth_bin_XXXXXX";
  ASSERT_NE(mkdtemp(tmpl), nullptr);
  const std::string db = std::string(tmpl) + "/store.db";
  auto [code, log] = RunToExit({bin, "--listen", "127.0.0.1:0", "--db", db, "--insecure", "--policy", "127.0.0.1:1"});
  EXPECT_EQ(code, 2);
  EXPECT_THAT(log, HasSubstr("--policy is not used: store_service does not call that service"));
  const std::string cfg = std::string(tmpl) + "/bad.textproto";
  ASSERT_TRUE(util::WriteFile(cfg, "server { listen_adress: \"x\" }\n").ok());
  std::tie(code, log) = RunToExit({bin, "--db", db, "--insecure", "--config", cfg});
  EXPECT_EQ(code, 2);
  EXPECT_THAT(log, HasSubstr("bad.textproto: not a valid concepttree.v1.ServiceConfig text proto"));
  EXPECT_FALSE(std::filesystem::exists(db));
  std::filesystem::remove_all(tmpl);
}

}  // namespace
}  // namespace concepttree::services
