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
#include "tests/fuzz/request_fuzzing.h"

namespace {

namespace v1 = concepttree::v1;
namespace fuzzing = concepttree::fuzzing;
using concepttree::services::StoreServiceImpl;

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


#define CT_UNARY(Method) CT_FUZZ_UNARY(Service(), Method)

// The unary RPCs, in a fixed order: the first input byte modulo their count picks one
// (tests/fuzz/corpus/store_requests/ seeds name the index in their file name).
const std::vector<fuzzing::Handler>& Handlers() {
  static const std::vector<fuzzing::Handler> h = {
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

}  // namespace

CT_FUZZ_REQUEST_ENTRY("fuzz_store_requests", Handlers)
