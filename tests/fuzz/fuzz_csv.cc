// The CSV reader (quoted fields, escapes, ragged rows) and its number parsing on arbitrary text:
// what `ctree tree fit` reads from a user's file.
#include <cstddef>
#include <cstdint>
#include <string_view>

#include "common/util/csv.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  namespace ut = concepttree::util;
  auto table = ut::ParseCsv(std::string_view(reinterpret_cast<const char*>(data), size), "fuzz");
  if (!table.ok()) return 0;
  for (size_t r = 0; r < table->rows.size() && r < 64; ++r)
    for (int c = 0; c < static_cast<int>(table->header.size()) && c < 64; ++c) (void)ut::ParseCsvNumber(*table, r, c);
  (void)ut::CsvEscape(std::string_view(reinterpret_cast<const char*>(data), size));
  return 0;
}
