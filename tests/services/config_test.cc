// The shipped example configs parse as concepttree.v1.ServiceConfig, and bad ones fail
// with a message naming the file.
#include <filesystem>
#include <set>
#include <string>
#include <vector>

#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "services/common/config.h"
#include "services/common/service_catalog.h"
#include "services/common/service_main.h"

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

// The catalog is the one table of services: each starts after the services it calls, its
// peer flag is a field of the config's Peers (so the flag and the config name the same
// thing), ports are distinct, and PeerArguments gives exactly the declared peers.
TEST(ServiceCatalog, PeersComeFirstAndNameConfigFields) {
  std::set<std::string> started, ports;
  for (const ServiceEntry& e : ServiceCatalog()) {
    for (const std::string& p : e.peers) {
      EXPECT_TRUE(started.count(p)) << e.name << " calls " << p << " which starts later (or is unknown)";
    }
    EXPECT_NE(v1::Peers::descriptor()->FindFieldByName(e.peer_flag), nullptr) << e.peer_flag;
    EXPECT_TRUE(ports.insert(e.default_address).second) << e.default_address;
    EXPECT_EQ(e.binary, e.name + "_service");
    EXPECT_EQ(FindService(e.name), &e);
    started.insert(e.name);
  }
  EXPECT_EQ(ServiceCatalog().size(), 7u);
  EXPECT_EQ(FindService("nonexistent"), nullptr);
  const auto args = PeerArguments("gateway", [](const std::string& peer) { return peer + ":1"; });
  EXPECT_EQ(args, (std::vector<std::string>{"--store", "store:1", "--policy", "policy:1", "--ingest", "ingest:1"}));
  EXPECT_TRUE(PeerArguments("store", [](const std::string&) { return "x"; }).empty());
  EXPECT_EQ(PeerArguments("trainer", [](const std::string&) { return "x"; }).size(), 6u);
}

// One spelling of each peer flag: the catalog's. Every peer flag it names is a defined flag
// (ServiceMain reads it by that name), and a name that is not is reported, not read as empty.
TEST(ServiceCatalog, EveryPeerFlagIsDefined) {
  int peers = 0;
  for (const ServiceEntry& e : ServiceCatalog()) {
    if (!IsPeerOfAService(e.name)) continue;
    ++peers;
    const absl::StatusOr<std::string> value = PeerFlagValue(e.peer_flag);
    EXPECT_TRUE(value.ok()) << e.peer_flag << ": " << value.status();
  }
  EXPECT_EQ(peers, 4);  // store, concept, policy, ingest
  EXPECT_EQ(PeerFlagValue("no_such_peer").status().code(), absl::StatusCode::kNotFound);
}

}  // namespace
}  // namespace concepttree::services
