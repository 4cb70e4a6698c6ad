// The shipped example configs parse as concepttree.v1.ServiceConfig, and bad ones fail
// with a message naming the file.
#include <filesystem>

#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "services/common/config.h"

namespace concepttree::services {
namespace {

TEST(ServiceConfig, ShippedExamplesParse) {
  const char* src = std::getenv("CT_SOURCE_DIR");
  ASSERT_NE(src, nullptr);
  int n = 0;
  for (const auto& e : std::filesystem::directory_iterator(std::string(src) + "/deploy/config")) {
    if (e.path().extension() != ".textproto") continue;
    auto cfg = LoadServiceConfig(e.path().string());
    EXPECT_TRUE(cfg.ok()) << e.path() << ": " << cfg.status();
    if (cfg.ok()) {
      const ServerOptions o = ServerOptionsFrom(*cfg, "x", "127.0.0.1:1");
      EXPECT_EQ(o.listen_address.rfind("127.0.0.1:", 0), 0u) << "examples bind loopback";
    }
    ++n;
  }
  EXPECT_GE(n, 2);
}

TEST(ServiceConfig, DefaultsAndErrors) {
  auto empty = LoadServiceConfig("");
  ASSERT_TRUE(empty.ok());
  const ServerOptions o = ServerOptionsFrom(*empty, "store", kDefaultStore);
  EXPECT_EQ(o.listen_address, "127.0.0.1:50054");
  EXPECT_EQ(o.max_message_bytes, 64 << 20);
  EXPECT_EQ(ClientDeadlineMs(*empty), 10000);
  const std::string bad = ::testing::TempDir() + "/bad.textproto";
  FILE* f = std::fopen(bad.c_str(), "w");
  std::fputs("server { no_such_field: 3 }", f);
  std::fclose(f);
  auto r = LoadServiceConfig(bad);
  ASSERT_FALSE(r.ok());
  EXPECT_THAT(std::string(r.status().message()), ::testing::HasSubstr("bad.textproto"));
  EXPECT_EQ(LoadServiceConfig("/nonexistent.textproto").status().code(), absl::StatusCode::kNotFound);
  EXPECT_EQ(PeerAddress("", "", "a:1"), "a:1");
  EXPECT_EQ(PeerAddress("", "b:2", "a:1"), "b:2");
  EXPECT_EQ(PeerAddress("c:3", "b:2", "a:1"), "c:3");
}

}  // namespace
}  // namespace concepttree::services
