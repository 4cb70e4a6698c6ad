// Identifiers that travel into logs, file names, SQL rows and map keys (robot, camera, episode
// ids): 1 to 64 characters of [A-Za-z0-9._:-]. Anything else — a newline that would forge a log
// line, a path separator, an empty or endless id — is refused with the field's name.
//
//   RETURN_IF_ERROR(util::CheckIdentifier("robot_id", frame.robot_id()));
//
// Thread-safety: pure function.
#pragma once

#include <cstddef>

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/string_view.h"

namespace concepttree::util {

inline constexpr size_t kMaxIdentifierLength = 64;

inline absl::Status CheckIdentifier(absl::string_view field, absl::string_view value) {
  if (value.empty()) return absl::InvalidArgumentError(absl::StrCat(field, " is empty"));
  if (value.size() > kMaxIdentifierLength)
    return absl::InvalidArgumentError(
        absl::StrCat(field, " is ", value.size(), " characters long; at most ", kMaxIdentifierLength));
  for (size_t i = 0; i < value.size(); ++i) {
    const unsigned char c = static_cast<unsigned char>(value[i]);
    const bool ok = (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '.' ||
                    c == '_' || c == ':' || c == '-';
    if (!ok)
      return absl::InvalidArgumentError(absl::StrCat(field, " has character ", static_cast<int>(c), " at position ",
                                                     i, "; ids use only letters, digits and . _ : -"));
  }
  return absl::OkStatus();
}

}  // namespace concepttree::util
