// ctree sub-command registry. Each command group (tree, sim, store, ...) registers its
// commands; main.cc dispatches "ctree <group> <command> [flags]".
#pragma once

#include <functional>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "tools/ctree/args.h"

namespace concepttree::cli {

struct Command {
  std::string group;    // "tree"
  std::string name;     // "fit"
  std::string summary;  // one line
  std::string usage;    // full --help text
  std::set<std::string> boolean_flags;
  std::function<absl::Status(Args&)> run;
};

// Usage errors (bad flags) are InvalidArgument from Args; they exit with code 2.
std::vector<Command> TreeCommands();

}  // namespace concepttree::cli
