#include "common/util/csv.h"

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <sstream>

#include "absl/strings/str_cat.h"

namespace concepttree::util {

int CsvTable::ColumnIndex(std::string_view name) const {
  for (size_t i = 0; i < header.size(); ++i)
    if (header[i] == name) return static_cast<int>(i);
  return -1;
}

// Long by design: one state machine over the characters (RFC 4180 quoting), with line-numbered
// errors.
absl::StatusOr<CsvTable> ParseCsv(std::string_view text, std::string source) {
  CsvTable t;
  t.source = std::move(source);
  if (text.size() >= 3 && text.substr(0, 3) == "\xEF\xBB\xBF") text.remove_prefix(3);  // UTF-8 BOM
  std::vector<std::string> record;
  std::string field;
  int line = 1, record_line = 1;
  bool in_quotes = false, field_was_quoted = false, any = false;
  size_t i = 0;
  auto end_record = [&]() -> absl::Status {
    record.push_back(std::move(field));
    field.clear();
    field_was_quoted = false;
    {
      if (t.header.empty()) {
        t.header = std::move(record);
      } else {
        if (record.size() != t.header.size())
          return absl::InvalidArgumentError(absl::StrCat(t.source, ":", record_line, ": row has ", record.size(),
                                                         " fields but the header has ", t.header.size()));
        t.rows.push_back(std::move(record));
        t.row_lines.push_back(record_line);
      }
    }
    record.clear();
    return absl::OkStatus();
  };
  while (i < text.size()) {
    const char c = text[i];
    any = true;
    if (in_quotes) {
      if (c == '"') {
        if (i + 1 < text.size() && text[i + 1] == '"') {
          field.push_back('"');
          i += 2;
          continue;
        }
        in_quotes = false;
        ++i;
        if (i < text.size() && text[i] != ',' && text[i] != '\n' && text[i] != '\r')
          return absl::InvalidArgumentError(absl::StrCat(t.source, ":", line, ": column ", record.size() + 1,
                                                         ": text after a closing quote"));
        continue;
      }
      if (c == '\n') ++line;
      field.push_back(c);
      ++i;
      continue;
    }
    if (c == '"') {
      if (!field.empty())
        return absl::InvalidArgumentError(absl::StrCat(t.source, ":", line, ": column ", record.size() + 1,
                                                       ": quote inside an unquoted field"));
      in_quotes = true;
      field_was_quoted = true;
      ++i;
    } else if (c == ',') {
      record.push_back(std::move(field));
      field.clear();
      field_was_quoted = false;
      ++i;
    } else if (c == '\r' || c == '\n') {
      if (c == '\r' && i + 1 < text.size() && text[i + 1] == '\n') ++i;
      ++i;
      if (!(record.empty() && field.empty() && !field_was_quoted)) {
        absl::Status s = end_record();
        if (!s.ok()) return s;
      }
      ++line;
      record_line = line;
    } else {
      field.push_back(c);
      ++i;
    }
  }
  if (in_quotes)
    return absl::InvalidArgumentError(absl::StrCat(t.source, ":", record_line, ": unterminated quoted field"));
  if (any && !(record.empty() && field.empty() && !field_was_quoted)) {
    absl::Status s = end_record();
    if (!s.ok()) return s;
  }
  if (t.header.empty()) return absl::InvalidArgumentError(absl::StrCat(t.source, ": empty CSV (no header row)"));
  for (size_t a = 0; a < t.header.size(); ++a)
    for (size_t b = a + 1; b < t.header.size(); ++b)
      if (t.header[a] == t.header[b])
        return absl::InvalidArgumentError(
            absl::StrCat(t.source, ":1: duplicate column name '", t.header[a], "'"));
  return t;
}

absl::StatusOr<std::string> ReadFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return absl::NotFoundError(absl::StrCat("cannot open '", path, "': ", std::strerror(errno)));
  std::ostringstream ss;
  ss << in.rdbuf();
  if (in.bad()) return absl::DataLossError(absl::StrCat("error reading '", path, "'"));
  return ss.str();
}

absl::Status WriteFile(const std::string& path, std::string_view content) {
  // Write to a temporary file and rename, so a crash never leaves a half-written file.
  const std::string tmp = path + ".tmp";
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    if (!out) return absl::PermissionDeniedError(absl::StrCat("cannot write '", tmp, "': ", std::strerror(errno)));
    out.write(content.data(), static_cast<std::streamsize>(content.size()));
    out.flush();
    if (!out) return absl::DataLossError(absl::StrCat("error writing '", tmp, "'"));
  }
  if (std::rename(tmp.c_str(), path.c_str()) != 0)
    return absl::PermissionDeniedError(absl::StrCat("cannot rename '", tmp, "' to '", path, "': ", std::strerror(errno)));
  return absl::OkStatus();
}

namespace {

// UNAVAILABLE naming the failed step of a durable write and errno.
absl::Status DurableWriteError(const std::string& step, const std::string& path) {
  return absl::UnavailableError(absl::StrCat("cannot ", step, " for '", path, "': ", std::strerror(errno)));
}

}  // namespace

absl::Status WriteFileDurably(const std::string& path, std::string_view content) {
  const std::string tmp = path + ".tmp";
  const auto failed = [&](const std::string& step) { return DurableWriteError(step, path); };
  const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) return failed("create " + tmp);
  size_t written = 0;
  while (written < content.size()) {
    const ssize_t n = ::write(fd, content.data() + written, content.size() - written);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) {
      const absl::Status s = failed("write " + tmp);
      ::close(fd);
      return s;
    }
    written += static_cast<size_t>(n);
  }
  if (::close(fd) != 0) return failed("close " + tmp);
  return CommitFileDurably(tmp, path);  // fsync, rename, fsync of the directory
}

absl::Status CommitFileDurably(const std::string& tmp, const std::string& path) {
  const auto failed = [&](const std::string& step) { return DurableWriteError(step, path); };
  const int fd = ::open(tmp.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) return failed("open " + tmp);
  const int synced = ::fsync(fd);
  ::close(fd);
  if (synced != 0) return failed("fsync " + tmp);
  if (std::rename(tmp.c_str(), path.c_str()) != 0) return failed("rename " + tmp);
  const size_t slash = path.rfind('/');
  const std::string dir = slash == std::string::npos ? "." : (slash == 0 ? "/" : path.substr(0, slash));
  const int dfd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (dfd < 0) return failed("open directory " + dir);
  const int rc = ::fsync(dfd);
  ::close(dfd);
  if (rc != 0) return failed("fsync directory " + dir);
  return absl::OkStatus();
}

absl::StatusOr<CsvTable> ReadCsvFile(const std::string& path) {
  auto text = ReadFile(path);
  if (!text.ok()) return text.status();
  return ParseCsv(*text, path);
}

std::string CsvEscape(std::string_view f) {
  bool need = f.find_first_of(",\"\r\n") != std::string_view::npos ||
              (!f.empty() && (f.front() == ' ' || f.back() == ' '));
  if (!need) return std::string(f);
  std::string out = "\"";
  for (char c : f) {
    if (c == '"') out.push_back('"');
    out.push_back(c);
  }
  out.push_back('"');
  return out;
}

absl::StatusOr<double> ParseCsvNumber(const CsvTable& t, size_t row, int col) {
  const std::string& s = t.rows[row][col];
  auto where = [&]() { return absl::StrCat(t.source, ":", t.row_lines[row], ": column '", t.header[col], "'"); };
  size_t b = 0, e = s.size();
  while (b < e && (s[b] == ' ' || s[b] == '\t')) ++b;
  while (e > b && (s[e - 1] == ' ' || s[e - 1] == '\t')) --e;
  if (b == e) return absl::InvalidArgumentError(absl::StrCat(where(), ": empty value, expected a number"));
  const std::string trimmed = s.substr(b, e - b);
  char* endp = nullptr;
  errno = 0;
  const double v = std::strtod(trimmed.c_str(), &endp);
  if (endp != trimmed.c_str() + trimmed.size())
    return absl::InvalidArgumentError(absl::StrCat(where(), ": '", s, "' is not a number"));
  if (std::isnan(v)) return absl::InvalidArgumentError(absl::StrCat(where(), ": value is NaN"));
  if (std::isinf(v) || (errno == ERANGE && std::abs(v) > 1))
    return absl::InvalidArgumentError(absl::StrCat(where(), ": value '", s, "' is infinite or out of range"));
  return v;
}

}  // namespace concepttree::util
