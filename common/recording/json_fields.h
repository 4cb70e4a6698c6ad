// Typed reads of JSON fields with errors that name the file and the field, for the
// episode directory's manifest (episode_dir.h) and the simulator's sections of it.
//
//   ASSIGN_OR_RETURN(std::string task, json::String(j, "task", source, ""));
//   // "…/episode.json: skills[2]: missing field 'skill'"
//
// All errors are InvalidArgument, formatted "<source>: <where>: <what>".
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "nlohmann/json.hpp"

namespace concepttree::recording::json {

using Json = nlohmann::json;

absl::Status Bad(const std::string& source, const std::string& where, const std::string& what);

// The member `key` of object `obj`; nullptr when absent or null and not `required`.
absl::StatusOr<const Json*> Field(const Json& obj, const char* key, const std::string& source,
                                  const std::string& where, bool required = true);
absl::StatusOr<std::string> String(const Json& obj, const char* key, const std::string& source,
                                   const std::string& where);
absl::StatusOr<int64_t> Integer(const Json& obj, const char* key, const std::string& source, const std::string& where);
absl::StatusOr<double> Number(const Json& obj, const char* key, const std::string& source, const std::string& where);

// An array of exactly `n` values: 0/1 integers, or finite numbers.
absl::StatusOr<std::vector<uint8_t>> BinaryVector(const Json& obj, const char* key, size_t n,
                                                  const std::string& source, const std::string& where);
absl::StatusOr<std::vector<float>> NumberVector(const Json& obj, const char* key, size_t n, const std::string& source,
                                                const std::string& where);

// `v` with 4 significant digits (the manifest stays small and diffable).
double Round4(double v);

}  // namespace concepttree::recording::json
