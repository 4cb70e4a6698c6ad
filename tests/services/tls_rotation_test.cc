// Certificates changed without a restart, and revoked ones refused (issue 10's "CRL / rotation"):
// a store_service whose certificate files are replaced on disk by another CA's serves the new
// CA's clients and refuses the old CA's within --tls_refresh_s, with the same pid; a certificate
// revoked with `make_certs.sh --revoke` fails its handshake at a service given the CRL, also when
// the service was already running (no restart), and a client given the CRL refuses a revoked
// server.
#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <thread>

#include "absl/strings/str_cat.h"
#include "grpc/health/v1/health.grpc.pb.h"
#include "gtest/gtest.h"
#include "services/common/security.h"
#include "services/common/server.h"
#include "tests/services/local_stack.h"
#include "tests/services/service_process.h"

namespace concepttree {
namespace {

namespace fs = std::filesystem;

// The status of a health check as `identity` from `cert_dir`, on a fresh channel.
grpc::StatusCode HealthAs(const std::string& addr, const std::string& cert_dir, const std::string& identity) {
  auto sec = services::LoadTlsDir(cert_dir, identity);
  EXPECT_TRUE(sec.ok()) << sec.status();
  if (!sec.ok()) return grpc::StatusCode::INTERNAL;
  auto stub = grpc::health::v1::Health::NewStub(services::MakeChannel(addr, *sec));
  grpc::ClientContext ctx;
  services::SetDeadline(&ctx, 2000);
  grpc::health::v1::HealthCheckRequest req;
  grpc::health::v1::HealthCheckResponse resp;
  return stub->Check(&ctx, req, &resp).error_code();
}

// A store_service on mutual TLS with the certificates in `tls_dir`.
struct Store : testing::SpawnedService {
  Store(const std::string& tls_dir, const std::string& data, int refresh_s)
      : SpawnedService({testing::BinaryDir() + "/store_service", "--listen", "127.0.0.1:0", "--tls_dir", tls_dir,
                        "--db", data + "/store.db", "--tls_refresh_s", std::to_string(refresh_s)},
                       data + "/store.log") {}
};

std::string TempDir() {
  char tmpl[] = "/tmp/ct_tls_rotation_XXXXXX";
  return mkdtemp(tmpl) ? tmpl : "";
}

// Replaces dst/name by src/name the way a deployment would: write beside, then rename.
void Replace(const std::string& src, const std::string& dst, const std::string& name) {
  fs::copy_file(src + "/" + name, dst + "/" + name + ".new", fs::copy_options::overwrite_existing);
  fs::rename(dst + "/" + name + ".new", dst + "/" + name);
}

TEST(TlsRotation, ReplacedCertificateFilesAreUsedWithoutARestart) {
  const std::string old_ca = testing::MakeTestCertificates("store:service operator:operator");
  const std::string new_ca = testing::MakeTestCertificates("store:service operator:operator");
  ASSERT_FALSE(old_ca.empty());
  ASSERT_FALSE(new_ca.empty());
  const std::string live = TempDir(), data = TempDir();
  for (const char* f : {"ca.pem", "store.pem", "store.key"}) fs::copy_file(old_ca + "/" + f, live + "/" + f);
  Store store(live, data, /*refresh_s=*/1);
  ASSERT_FALSE(store.address.empty()) << "store_service did not start; see " << store.log;
  EXPECT_EQ(HealthAs(store.address, old_ca, "operator"), grpc::StatusCode::OK);
  EXPECT_NE(HealthAs(store.address, new_ca, "operator"), grpc::StatusCode::OK) << "another CA's client before the change";

  for (const char* f : {"store.key", "store.pem", "ca.pem"}) Replace(new_ca, live, f);
  grpc::StatusCode now = grpc::StatusCode::UNKNOWN;
  for (int i = 0; i < 50 && now != grpc::StatusCode::OK; ++i) {  // bounded: 10 s against a 1 s refresh
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
    now = HealthAs(store.address, new_ca, "operator");
  }
  EXPECT_EQ(now, grpc::StatusCode::OK) << "the new CA's operator is not served after the files changed";
  EXPECT_NE(HealthAs(store.address, old_ca, "operator"), grpc::StatusCode::OK)
      << "the old CA's operator is still served after its CA was replaced";
  EXPECT_TRUE(store.Alive()) << "rotation must not restart the service";
  for (const auto& d : {old_ca, new_ca, live, data}) fs::remove_all(d);
}

// Runs make_certs.sh's revocation of `name` in `certs`.
int Revoke(const std::string& certs, const std::string& name) {
  const char* src = std::getenv("CT_SOURCE_DIR");
  return std::system(absl::StrCat(src ? src : ".", "/scripts/make_certs.sh ", certs, " --revoke ", name, " > /dev/null").c_str());
}

TEST(TlsRevocation, ACertificateRevokedWhileTheServiceRunsIsRefusedWithoutARestart) {
  const std::string certs = testing::MakeTestCertificates("store:service operator:operator viewer:viewer");
  ASSERT_FALSE(certs.empty());
  ASSERT_TRUE(fs::is_directory(certs + "/crl")) << "a new CA comes with its (empty) revocation list";
  const std::string data = TempDir();
  Store store(certs, data, 60);
  ASSERT_FALSE(store.address.empty()) << "store_service did not start; see " << store.log;
  ASSERT_EQ(HealthAs(store.address, certs, "viewer"), grpc::StatusCode::OK) << "the viewer before its revocation";

  ASSERT_EQ(Revoke(certs, "viewer"), 0);
  grpc::StatusCode now = grpc::StatusCode::OK;
  for (int i = 0; i < 25 && now == grpc::StatusCode::OK; ++i) {  // bounded: 5 s; the lookup is per handshake
    now = HealthAs(store.address, certs, "viewer");
    if (now == grpc::StatusCode::OK) std::this_thread::sleep_for(std::chrono::milliseconds(200));
  }
  EXPECT_EQ(now, grpc::StatusCode::UNAVAILABLE) << "the running store still serves the revoked viewer";
  EXPECT_EQ(HealthAs(store.address, certs, "operator"), grpc::StatusCode::OK) << "the others are still served";

  ASSERT_EQ(Revoke(certs, "operator"), 0);  // a second revocation, a second new list file
  now = grpc::StatusCode::OK;
  for (int i = 0; i < 25 && now == grpc::StatusCode::OK; ++i) {
    now = HealthAs(store.address, certs, "operator");
    if (now == grpc::StatusCode::OK) std::this_thread::sleep_for(std::chrono::milliseconds(200));
  }
  EXPECT_EQ(now, grpc::StatusCode::UNAVAILABLE) << "the second revocation is not seen by the running store";
  EXPECT_EQ(HealthAs(store.address, certs, "viewer"), grpc::StatusCode::UNAVAILABLE);
  EXPECT_TRUE(store.Alive()) << "a revocation must not need a restart";
  for (const auto& d : {certs, data}) fs::remove_all(d);
}

TEST(TlsRevocation, ARevokedCertificateFailsItsHandshakeBothWays) {
  const std::string certs = testing::MakeTestCertificates("store:service operator:operator viewer:viewer");
  ASSERT_FALSE(certs.empty());
  ASSERT_EQ(Revoke(certs, "viewer"), 0);
  ASSERT_TRUE(fs::is_directory(certs + "/crl"));
  const std::string data = TempDir();
  {
    Store store(certs, data, 60);
    ASSERT_FALSE(store.address.empty()) << "store_service did not start; see " << store.log;
    EXPECT_EQ(HealthAs(store.address, certs, "operator"), grpc::StatusCode::OK);
    EXPECT_EQ(HealthAs(store.address, certs, "viewer"), grpc::StatusCode::UNAVAILABLE)
        << "the revoked viewer's handshake must fail";
  }
  // The server's own certificate revoked: a client holding the list refuses it.
  ASSERT_EQ(Revoke(certs, "store"), 0);
  const std::string server_dir = TempDir();  // the server without the list, so only the client checks
  for (const char* f : {"ca.pem", "store.pem", "store.key"}) fs::copy_file(certs + "/" + f, server_dir + "/" + f);
  const std::string data2 = TempDir();  // a log of its own: the address is read from it
  Store revoked(server_dir, data2, 60);
  ASSERT_FALSE(revoked.address.empty()) << "store_service did not start; see " << revoked.log;
  EXPECT_EQ(HealthAs(revoked.address, certs, "operator"), grpc::StatusCode::UNAVAILABLE)
      << "a client with the list must refuse the revoked server";
  EXPECT_EQ(HealthAs(revoked.address, server_dir, "store"), grpc::StatusCode::OK) << "without the list it connects";
  for (const auto& d : {certs, data, data2, server_dir}) fs::remove_all(d);
}

}  // namespace
}  // namespace concepttree
