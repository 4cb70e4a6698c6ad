#include "tools/ctree/client.h"

#include <cctype>
#include <cstdlib>
#include <filesystem>

#include "absl/strings/ascii.h"
#include "absl/strings/str_cat.h"
#include "common/util/csv.h"
#include "common/util/status_macros.h"
#include "grpc/health/v1/health.grpc.pb.h"
#include "nlohmann/json.hpp"
#include "services/common/server.h"

namespace concepttree::cli {

std::string EnumLabel(const std::string& name, const std::string& prefix) {
  if (name.empty()) return "unknown";
  std::string label = name.rfind(prefix, 0) == 0 ? name.substr(prefix.size()) : name;
  for (char& c : label) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return label;
}

std::string StackAddresses::Of(const std::string& s) const {
  if (s == "ingest") return ingest;
  if (s == "concept") return concept_addr;
  if (s == "policy") return policy;
  if (s == "store") return store;
  if (s == "trainer") return trainer;
  if (s == "labeler") return labeler;
  return gateway;
}

absl::Status SaveAddresses(const std::string& dir, const StackAddresses& a) {
  nlohmann::json j = {{"ingest", a.ingest}, {"concept", a.concept_addr}, {"policy", a.policy},
                      {"store", a.store},   {"trainer", a.trainer},      {"gateway", a.gateway},
                      {"labeler", a.labeler},
                      {"tls_dir", a.tls_dir}};
  return util::WriteFile(dir + "/stack.json", j.dump(2) + "\n");
}

absl::StatusOr<StackAddresses> LoadAddresses(const std::string& dir) {
  auto t = util::ReadFile(dir + "/stack.json");
  if (!t.ok()) return t.status();
  StackAddresses a;
  try {
    auto j = nlohmann::json::parse(*t);
    a.ingest = j.value("ingest", a.ingest);
    a.concept_addr = j.value("concept", a.concept_addr);
    a.policy = j.value("policy", a.policy);
    a.store = j.value("store", a.store);
    a.trainer = j.value("trainer", a.trainer);
    a.gateway = j.value("gateway", a.gateway);
    a.labeler = j.value("labeler", a.labeler);
    a.tls_dir = j.value("tls_dir", a.tls_dir);
  } catch (const std::exception& e) {
    return absl::DataLossError(absl::StrCat(dir, "/stack.json: ", e.what()));
  }
  return a;
}

absl::StatusOr<StackAddresses> AddressesFromFlags(Args& a, bool allow_base_port) {
  StackAddresses s;
  const std::string data = a.Get("data", "");
  if (!data.empty() && std::filesystem::exists(data + "/stack.json")) {
    auto l = LoadAddresses(data);
    if (!l.ok()) return l.status();
    s = *l;
  } else if (data.empty() && std::filesystem::exists("var/ctree/stack.json") && !allow_base_port) {
    auto l = LoadAddresses("var/ctree");
    if (l.ok()) s = *l;
  }
  if (allow_base_port) {
    const std::string host = a.Get("host", "127.0.0.1");
    auto base = a.Int("base-port", 50051);
    if (!base.ok()) return base.status();
    if (*base <= 0 || *base > 65530) return absl::InvalidArgumentError("--base-port must be in 1..65530");
    s.ingest = absl::StrCat(host, ":", *base + 0);
    s.concept_addr = absl::StrCat(host, ":", *base + 1);
    s.policy = absl::StrCat(host, ":", *base + 2);
    s.store = absl::StrCat(host, ":", *base + 3);
    s.trainer = absl::StrCat(host, ":", *base + 4);
    s.gateway = absl::StrCat(host, ":", *base + 5);
    s.labeler = absl::StrCat(host, ":", *base + 6);
  }
  s.ingest = a.Get("ingest", s.ingest);
  s.concept_addr = a.Get("concept", s.concept_addr);
  s.policy = a.Get("policy", s.policy);
  s.store = a.Get("store", s.store);
  s.trainer = a.Get("trainer", s.trainer);
  s.gateway = a.Get("gateway", s.gateway);
  s.labeler = a.Get("labeler", s.labeler);
  s.tls_dir = a.Get("tls-dir", s.tls_dir);
  if (!s.tls_dir.empty()) {
    std::error_code ec;
    const auto abs = std::filesystem::absolute(s.tls_dir, ec);
    if (!ec) s.tls_dir = abs.string();
  }
  if (auto st = UseTls(s.tls_dir, a.Get("identity", "operator")); !st.ok()) return st;
  return s;
}

absl::Status UseTls(const std::string& tls_dir, const std::string& identity) {
  if (tls_dir.empty()) {
    services::SetClientSecurity(services::Security{});
    return absl::OkStatus();
  }
  auto sec = services::LoadTlsDir(tls_dir, identity);
  if (!sec.ok()) return sec.status();
  services::SetClientSecurity(*sec);
  return absl::OkStatus();
}

std::string CheckHealth(const std::string& address, int deadline_ms) {
  auto stub = grpc::health::v1::Health::NewStub(services::MakeChannel(address));
  grpc::ClientContext ctx;
  services::SetDeadline(&ctx, deadline_ms);
  grpc::health::v1::HealthCheckRequest req;
  grpc::health::v1::HealthCheckResponse resp;
  const grpc::Status s = stub->Check(&ctx, req, &resp);
  if (!s.ok()) return s.error_code() == grpc::StatusCode::UNAVAILABLE || s.error_code() == grpc::StatusCode::DEADLINE_EXCEEDED
                          ? "UNREACHABLE"
                          : absl::StrCat("ERROR ", s.error_message());
  return grpc::health::v1::HealthCheckResponse::ServingStatus_Name(resp.status());
}

int ClientDeadline(Args& a) {
  auto d = a.Int("deadline-ms", 30000);
  return d.ok() && *d > 0 ? *d : 30000;
}

absl::StatusOr<std::string> ApiKeyFromFlags(Args& a) {
  const std::string file = a.Get("api-key-file", "");
  if (!file.empty()) {
    ASSIGN_OR_RETURN(std::string key, util::ReadFile(file));
    key = std::string(absl::StripAsciiWhitespace(key));
    if (key.empty()) return absl::InvalidArgumentError(absl::StrCat("--api-key-file ", file, " is empty"));
    return key;
  }
  const char* env = std::getenv("OPENAI_API_KEY");
  return std::string(env == nullptr ? "" : env);
}

absl::StatusOr<std::string> OneId(Args& a, const std::string& cmd) {
  if (a.positional().size() != 1) return absl::InvalidArgumentError(absl::StrCat("give one decision id: ctree ", cmd, " DECISION"));
  return a.positional()[0];
}

}  // namespace concepttree::cli
