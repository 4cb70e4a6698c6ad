#include <cmath>
#include "tools/ctree/args.h"

#include <cerrno>
#include <cstdlib>

#include "absl/strings/str_cat.h"

namespace concepttree::cli {

Args::Args(int argc, char** argv, int first, const std::set<std::string>& boolean_flags) : boolean_(boolean_flags) {
  for (int i = first; i < argc; ++i) {
    std::string a = argv[i];
    if (a == "--help" || a == "-h") {
      help_ = true;
      continue;
    }
    if (a.rfind("--", 0) == 0 && a.size() > 2) {
      std::string name = a.substr(2), value;
      const size_t eq = name.find('=');
      if (eq != std::string::npos) {
        value = name.substr(eq + 1);
        name = name.substr(0, eq);
      } else if (boolean_.count(name)) {
        value = "true";
      } else if (i + 1 < argc) {
        value = argv[++i];
      } else {
        parse_status_ = absl::InvalidArgumentError(absl::StrCat("flag --", name, " needs a value"));
        continue;
      }
      flags_.emplace(name, value);
    } else {
      positional_.push_back(a);
    }
  }
}

bool Args::Has(const std::string& name) {
  used_.insert(name);
  return flags_.count(name) > 0;
}

absl::StatusOr<std::string> Args::Required(const std::string& name) {
  used_.insert(name);
  auto it = flags_.find(name);
  if (it == flags_.end()) return absl::InvalidArgumentError(absl::StrCat("missing required flag --", name));
  return it->second;
}

std::string Args::Get(const std::string& name, const std::string& fallback) {
  used_.insert(name);
  auto it = flags_.find(name);
  return it == flags_.end() ? fallback : it->second;
}

std::vector<std::string> Args::All(const std::string& name) {
  used_.insert(name);
  std::vector<std::string> out;
  for (auto [it, end] = flags_.equal_range(name); it != end; ++it) out.push_back(it->second);
  return out;
}

absl::StatusOr<int> Args::Int(const std::string& name, int fallback) {
  used_.insert(name);
  auto it = flags_.find(name);
  if (it == flags_.end()) return fallback;
  char* end = nullptr;
  errno = 0;
  const long v = std::strtol(it->second.c_str(), &end, 10);
  if (it->second.empty() || *end != '\0' || errno == ERANGE || v < INT32_MIN || v > INT32_MAX)
    return absl::InvalidArgumentError(absl::StrCat("flag --", name, ": '", it->second, "' is not an integer"));
  return static_cast<int>(v);
}

absl::StatusOr<double> Args::Double(const std::string& name, double fallback) {
  used_.insert(name);
  auto it = flags_.find(name);
  if (it == flags_.end()) return fallback;
  char* end = nullptr;
  errno = 0;
  const double v = std::strtod(it->second.c_str(), &end);
  if (it->second.empty() || *end != '\0' || errno == ERANGE || !std::isfinite(v))
    return absl::InvalidArgumentError(absl::StrCat("flag --", name, ": '", it->second, "' is not a number"));
  return v;
}

bool Args::Bool(const std::string& name) {
  used_.insert(name);
  auto it = flags_.find(name);
  return it != flags_.end() && it->second != "false" && it->second != "0";
}

absl::Status Args::CheckAllUsed() const {
  if (!parse_status_.ok()) return parse_status_;
  for (const auto& [name, value] : flags_)
    if (!used_.count(name)) return absl::InvalidArgumentError(absl::StrCat("unknown flag --", name, " (see --help)"));
  return absl::OkStatus();
}

}  // namespace concepttree::cli
