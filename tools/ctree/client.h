// ctree as a client of the services: where they listen, and health checks.
#pragma once

#include <string>

#include "absl/status/statusor.h"
#include "services/common/service_catalog.h"
#include "tools/ctree/args.h"

namespace concepttree::cli {

struct StackAddresses {
  std::string ingest = services::kDefaultIngest;
  std::string concept_addr = services::kDefaultConcept;
  std::string policy = services::kDefaultPolicy;
  std::string store = services::kDefaultStore;
  std::string trainer = services::kDefaultTrainer;
  std::string gateway = services::kDefaultGateway;
  std::string labeler = services::kDefaultLabeler;
  // Mutual TLS: the certificates' directory (scripts/make_certs.sh); empty = plaintext.
  std::string tls_dir;
  std::string Of(const std::string& service) const;
};

// From --host/--base-port (stack up), --data DIR (the addresses `stack up` saved there),
// and per-service overrides --store, --policy, --trainer, --concept, --ingest, --gateway,
// --labeler.
// Also sets this process's TLS: --tls-dir DIR (else the one the stack saved) with the
// certificate --identity NAME (default "operator").
absl::StatusOr<StackAddresses> AddressesFromFlags(Args& a, bool allow_base_port = false);
// TLS for ctree's own calls from a certificates' directory; plaintext when `tls_dir` is empty.
absl::Status UseTls(const std::string& tls_dir, const std::string& identity);
absl::Status SaveAddresses(const std::string& data_dir, const StackAddresses& a);
absl::StatusOr<StackAddresses> LoadAddresses(const std::string& data_dir);

// "SERVING", "NOT_SERVING", "UNREACHABLE", ...
std::string CheckHealth(const std::string& address, int deadline_ms);

// How ctree prints a proto enum value: its name without `prefix`, in lower case
// (EnumLabel(v1::TrainingStage_Name(s), "TRAINING_STAGE_") == "concept_layer"); "unknown"
// for a number this build does not know.
std::string EnumLabel(const std::string& name, const std::string& prefix);

// The --help lines of a command that talks only to the store.
inline constexpr char kStoreAddressHelp[] =
    "  Store address: --data DIR (DIR/stack.json from `ctree stack up`) or --store ADDR; default\n"
    "  var/ctree/stack.json, else 127.0.0.1:50054. --deadline-ms N (default 30000).\n";

// Deadline for client calls (--deadline-ms, default 30000).
int ClientDeadline(Args& a);

// An OpenAI-compatible endpoint's API key: the contents of --api-key-file FILE (trimmed; an
// empty file is an error), else $OPENAI_API_KEY, else "" (local servers need none).
absl::StatusOr<std::string> ApiKeyFromFlags(Args& a);

// The one positional argument of `ctree <cmd> DECISION`; InvalidArgument naming the usage.
absl::StatusOr<std::string> OneId(Args& a, const std::string& cmd);

}  // namespace concepttree::cli
