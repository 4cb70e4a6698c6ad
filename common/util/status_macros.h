// Status propagation helpers in the style of Abseil / YDF.
//
//   absl::StatusOr<Model> Load(...) {
//     RETURN_IF_ERROR(CheckHeader(bytes));
//     ASSIGN_OR_RETURN(auto tree, ParseTree(bytes));
//     ...
//   }
//
// Thread-safety: macros only.
#pragma once

#include "absl/status/status.h"
#include "absl/status/statusor.h"

#define CT_CONCAT_INNER_(a, b) a##b
#define CT_CONCAT_(a, b) CT_CONCAT_INNER_(a, b)

#define RETURN_IF_ERROR(expr)                        \
  do {                                               \
    ::absl::Status ct_status_ = (expr);              \
    if (!ct_status_.ok()) return ct_status_;         \
  } while (0)

#define CT_ASSIGN_OR_RETURN_IMPL_(tmp, lhs, expr)    \
  auto tmp = (expr);                                 \
  if (!tmp.ok()) return std::move(tmp).status();     \
  lhs = std::move(tmp).value()

#define ASSIGN_OR_RETURN(lhs, expr) \
  CT_ASSIGN_OR_RETURN_IMPL_(CT_CONCAT_(ct_statusor_, __LINE__), lhs, expr)
