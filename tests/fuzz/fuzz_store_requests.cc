// The store's request handling on arbitrary bytes: the first byte picks one of the store's
// unary RPCs, the rest is its request on the wire. The request is parsed as gRPC would and
// handed to StoreServiceImpl's handler, in-process, over one in-memory Store that every input
// writes into (so later inputs meet the rows earlier ones stored). ImportEpisode may read only
// below an empty import root. The server-streaming RPCs (ListFrames, Audit, Backup) need a
// live call and are left to bad_input_test.
//
// Beyond ASan / UBSan findings, a handler that answers INTERNAL, UNKNOWN or DATA_LOSS to a
// request that parsed is a finding (abort): bad input gets a precise status.
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>

#include <google/protobuf/stubs/logging.h>
#include <filesystem>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "common/store/store.h"
#include "services/store/store_service.h"

namespace {

namespace v1 = concepttree::v1;
using concepttree::services::StoreServiceImpl;
using Handler = std::function<grpc::Status(StoreServiceImpl&, const uint8_t*, size_t, bool*)>;

// One RPC: parse the request; run the handler when it parsed (`parsed` says so).
#define CT_UNARY(Method)                                                              \
  [](StoreServiceImpl& impl, const uint8_t* data, size_t size, bool* parsed) {        \
    v1::Method##Request request;                                                      \
    *parsed = request.ParseFromArray(data, static_cast<int>(size));                    \
    if (!*parsed) return grpc::Status::OK;                                             \
    v1::Method##Response response;                                                    \
    grpc::ServerContext ctx;                                                          \
    return impl.Method(&ctx, &request, &response);                                    \
  }

// The unary RPCs, in a fixed order: the first input byte modulo their count picks one
// (tests/fuzz/corpus/store_requests/ seeds name the index in their file name).
const std::vector<Handler>& Handlers() {
  static const std::vector<Handler> h = {
      CT_UNARY(PutConceptSet),   CT_UNARY(FreezeConceptSet), CT_UNARY(GetConceptSet),   CT_UNARY(ListConceptSets),
      CT_UNARY(PutSkillLibrary), CT_UNARY(GetSkillLibrary),  CT_UNARY(ListTasks),       CT_UNARY(ImportEpisode),
      CT_UNARY(CreateEpisode),   CT_UNARY(GetEpisode),       CT_UNARY(ListEpisodes),    CT_UNARY(PutFrame),
      CT_UNARY(GetFrame),        CT_UNARY(PutLabels),        CT_UNARY(ListLabels),      CT_UNARY(PutFeatures),
      CT_UNARY(GetFeatures),     CT_UNARY(PutModel),         CT_UNARY(GetModel),        CT_UNARY(ListModels),
      CT_UNARY(ActivateModel),   CT_UNARY(PutDecision),      CT_UNARY(GetDecision),     CT_UNARY(PutIntervention),
      CT_UNARY(ListInterventions), CT_UNARY(PutOverride),    CT_UNARY(ListOverrides),   CT_UNARY(PutCommand),
      CT_UNARY(ListCommands),    CT_UNARY(PutEpisodeReport), CT_UNARY(GetEpisodeReport),
  };
  return h;
}

StoreServiceImpl& Service() {
  static StoreServiceImpl* impl = [] {
    concepttree::store::StoreOptions opt;
    opt.database.path = ":memory:";
    auto store = concepttree::store::Store::Open(opt);
    if (!store.ok()) {
      std::fprintf(stderr, "fuzz_store_requests: %s\n", std::string(store.status().message()).c_str());
      std::abort();
    }
    const std::string root = std::filesystem::temp_directory_path() / "ct_fuzz_store_import_root";
    std::filesystem::create_directories(root);
    return new StoreServiceImpl(store->release(), {.import_root = root});
  }();
  return *impl;
}

}  // namespace

// protobuf logs every string field with invalid UTF-8 it parses; the fuzzer makes many.
extern "C" int LLVMFuzzerInitialize(int*, char***) {
  google::protobuf::SetLogHandler(nullptr);
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size < 1) return 0;
  const std::vector<Handler>& handlers = Handlers();
  bool parsed = false;
  const grpc::Status s = handlers[data[0] % handlers.size()](Service(), data + 1, size - 1, &parsed);
  if (parsed && (s.error_code() == grpc::StatusCode::INTERNAL || s.error_code() == grpc::StatusCode::UNKNOWN ||
                 s.error_code() == grpc::StatusCode::DATA_LOSS)) {
    std::fprintf(stderr, "fuzz_store_requests: handler %d answered %d: %s\n", data[0] % static_cast<int>(handlers.size()),
                 static_cast<int>(s.error_code()), s.error_message().c_str());
    std::abort();
  }
  return 0;
}
