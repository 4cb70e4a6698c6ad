// RFC 4180 CSV reading: a header row, then records; quoted fields may contain commas,
// quotes ("" inside quotes) and line breaks. CRLF and LF line ends are accepted.
//
//   ASSIGN_OR_RETURN(CsvTable t, ReadCsvFile("train.csv"));
//   int col = t.ColumnIndex("skill");
//
// Errors name the file, the line and the column. Thread-safety: pure functions.
#pragma once

#include <string>
#include <string_view>
#include <vector>

#include "absl/status/statusor.h"
#include "common/util/status_macros.h"

namespace concepttree::util {

struct CsvTable {
  std::string source;  // file name (or "<string>") used in error messages
  std::vector<std::string> header;
  std::vector<std::vector<std::string>> rows;
  std::vector<int> row_lines;  // 1-based line on which each row starts
  int ColumnIndex(std::string_view name) const;  // -1 if absent
};

absl::StatusOr<CsvTable> ParseCsv(std::string_view text, std::string source = "<string>");
absl::StatusOr<CsvTable> ReadCsvFile(const std::string& path);

// Quotes a field when it needs it (comma, quote, CR/LF, leading/trailing space).
std::string CsvEscape(std::string_view field);

// Parses a float field strictly (whole field, finite, not NaN); the error names the
// location: "<file>:<line>: column '<name>': ...".
absl::StatusOr<double> ParseCsvNumber(const CsvTable& t, size_t row, int col);

absl::StatusOr<std::string> ReadFile(const std::string& path);
absl::Status WriteFile(const std::string& path, std::string_view content);
// WriteFile that survives a power loss once it returns OK: the temporary file is fsync'ed
// before the rename and the directory after it. UNAVAILABLE names the failing step.
absl::Status WriteFileDurably(const std::string& path, std::string_view content);
// The durable tail of WriteFileDurably for a file written elsewhere: fsync `tmp`, rename it to
// `path`, fsync the directory.
absl::Status CommitFileDurably(const std::string& tmp, const std::string& path);

}  // namespace concepttree::util
