// The model file (magic, version, protobuf, then the tree's arrays) on arbitrary bytes: what
// the concept and policy services load from the store.
#include <cstddef>
#include <cstdint>
#include <string_view>

#include "common/model/model_file.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  namespace md = concepttree::model;
  auto model = md::ParseModelFile(std::string_view(reinterpret_cast<const char*>(data), size), "fuzz");
  if (model.ok() && model->has_tree()) (void)md::TreeFromProto(model->tree());
  return 0;
}
