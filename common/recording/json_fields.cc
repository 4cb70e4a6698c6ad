#include "common/recording/json_fields.h"

#include <cmath>
#include <cstdio>

#include "absl/strings/str_cat.h"
#include "common/util/status_macros.h"

namespace concepttree::recording::json {

absl::Status Bad(const std::string& source, const std::string& where, const std::string& what) {
  return absl::InvalidArgumentError(absl::StrCat(source, ": ", where.empty() ? "" : where + ": ", what));
}

absl::StatusOr<const Json*> Field(const Json& obj, const char* key, const std::string& source,
                                  const std::string& where, bool required) {
  if (!obj.is_object()) return Bad(source, where, "expected a JSON object");
  auto it = obj.find(key);
  if (it == obj.end() || it->is_null()) {
    if (!required) return static_cast<const Json*>(nullptr);
    return Bad(source, where, absl::StrCat("missing field '", key, "'"));
  }
  return &*it;
}

absl::StatusOr<std::string> String(const Json& obj, const char* key, const std::string& source,
                                   const std::string& where) {
  ASSIGN_OR_RETURN(const Json* v, Field(obj, key, source, where));
  if (!v->is_string()) return Bad(source, where, absl::StrCat("field '", key, "' must be a string"));
  return v->get<std::string>();
}

absl::StatusOr<int64_t> Integer(const Json& obj, const char* key, const std::string& source, const std::string& where) {
  ASSIGN_OR_RETURN(const Json* v, Field(obj, key, source, where));
  if (!v->is_number_integer()) return Bad(source, where, absl::StrCat("field '", key, "' must be an integer"));
  return v->get<int64_t>();
}

absl::StatusOr<double> Number(const Json& obj, const char* key, const std::string& source, const std::string& where) {
  ASSIGN_OR_RETURN(const Json* v, Field(obj, key, source, where));
  if (!v->is_number()) return Bad(source, where, absl::StrCat("field '", key, "' must be a number"));
  return v->get<double>();
}

namespace {

absl::StatusOr<const Json*> Array(const Json& obj, const char* key, size_t n, const std::string& source,
                                  const std::string& where) {
  ASSIGN_OR_RETURN(const Json* v, Field(obj, key, source, where));
  if (!v->is_array()) return Bad(source, where, absl::StrCat("'", key, "' must be an array"));
  if (v->size() != n)
    return Bad(source, where, absl::StrCat("'", key, "' has ", v->size(), " values, the concept set has ", n));
  return v;
}

}  // namespace

absl::StatusOr<std::vector<uint8_t>> BinaryVector(const Json& obj, const char* key, size_t n,
                                                  const std::string& source, const std::string& where) {
  ASSIGN_OR_RETURN(const Json* v, Array(obj, key, n, source, where));
  std::vector<uint8_t> out;
  out.reserve(n);
  for (size_t k = 0; k < n; ++k) {
    const Json& x = (*v)[k];
    if (!x.is_number_integer() || (x.get<int>() != 0 && x.get<int>() != 1))
      return Bad(source, where, absl::StrCat("'", key, "'[", k, "] must be 0 or 1, got ", x.dump()));
    out.push_back(static_cast<uint8_t>(x.get<int>()));
  }
  return out;
}

absl::StatusOr<std::vector<float>> NumberVector(const Json& obj, const char* key, size_t n, const std::string& source,
                                                const std::string& where) {
  ASSIGN_OR_RETURN(const Json* v, Array(obj, key, n, source, where));
  std::vector<float> out;
  out.reserve(n);
  for (size_t k = 0; k < n; ++k) {
    const Json& x = (*v)[k];
    if (!x.is_number() || !std::isfinite(x.get<double>()))
      return Bad(source, where, absl::StrCat("'", key, "'[", k, "] must be a finite number, got ", x.dump()));
    out.push_back(static_cast<float>(x.get<double>()));
  }
  return out;
}

double Round4(double v) {
  char buf[32];
  std::snprintf(buf, sizeof(buf), "%.4g", v);
  return std::stod(buf);
}

}  // namespace concepttree::recording::json
