// ctree sub-command registry. Each command group (tree, sim, store, ...) registers its
// commands; main.cc dispatches "ctree <group> <command> [flags]".
#pragma once

#include <functional>
#include <set>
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

// Every tools/ctree/*_commands.cc registers its group at static-initialisation time:
//   CT_REGISTER_COMMANDS(SimCommands);   // std::vector<Command> SimCommands();
std::vector<Command>& CommandRegistry();
struct CommandRegistrar {
  explicit CommandRegistrar(std::vector<Command> (*make)()) {
    for (auto& c : make()) CommandRegistry().push_back(std::move(c));
  }
};
#define CT_REGISTER_COMMANDS(fn) \
  static ::concepttree::cli::CommandRegistrar ct_registrar_##fn(&fn)

std::vector<Command> TreeCommands();

}  // namespace concepttree::cli
