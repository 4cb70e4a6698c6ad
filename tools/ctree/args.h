// Minimal command-line parsing for ctree sub-commands.
//
//   Args a(argc, argv, /*first=*/3);           // after "ctree tree fit"
//   ASSIGN_OR_RETURN(std::string data, a.Required("data"));
//   int depth = a.Int("max-depth", 7);
//   RETURN_IF_ERROR(a.CheckAllUsed());          // unknown flags are errors
//
// Flags are "--name value" or "--name=value"; a flag may repeat (All()). "--help" and
// "-h" set help(). Thread-safety: not thread-safe.
#pragma once

#include <map>
#include <set>
#include <string>
#include <vector>

#include "absl/status/statusor.h"

namespace concepttree::cli {

class Args {
 public:
  Args(int argc, char** argv, int first, const std::set<std::string>& boolean_flags = {});

  bool help() const { return help_; }
  const absl::Status& parse_status() const { return parse_status_; }
  const std::vector<std::string>& positional() const { return positional_; }

  bool Has(const std::string& name);
  absl::StatusOr<std::string> Required(const std::string& name);
  std::string Get(const std::string& name, const std::string& fallback);
  std::vector<std::string> All(const std::string& name);
  absl::StatusOr<int> Int(const std::string& name, int fallback);
  absl::StatusOr<double> Double(const std::string& name, double fallback);
  bool Bool(const std::string& name);
  // Error naming any flag that no Get/Has/... asked for.
  absl::Status CheckAllUsed() const;

 private:
  std::multimap<std::string, std::string> flags_;
  std::set<std::string> used_;
  std::set<std::string> boolean_;
  std::vector<std::string> positional_;
  bool help_ = false;
  absl::Status parse_status_;
};

}  // namespace concepttree::cli
