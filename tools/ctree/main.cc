// ctree: the ConceptTree command-line tool.
//   ctree <group> <command> [flags]      ctree --help      ctree <group> --help
#include <cstdio>
#include <string>
#include <vector>

#include "absl/strings/str_cat.h"
#include "tools/ctree/command.h"

namespace {

using concepttree::cli::Args;
using concepttree::cli::Command;

const std::vector<Command>& AllCommands() { return concepttree::cli::CommandRegistry(); }

void PrintOverview(const std::vector<Command>& cmds, const std::string& group) {
  std::printf("ctree - ConceptTree: an explainable high-level robot policy\n\n");
  std::printf("usage: ctree <group> <command> [flags]   (every command takes --help)\n\n");
  for (const auto& c : cmds)
    if (group.empty() || c.group == group)
      std::printf("  %-18s %s\n", (c.group + " " + c.name).c_str(), c.summary.c_str());
  std::printf("\nA stack with mutual TLS: every command that calls a service takes --tls-dir DIR\n"
              "[--identity NAME] (default operator; `ctree stack up --tls-dir DIR` saves DIR for later commands).\n");
}

}  // namespace

namespace concepttree::cli {
std::vector<Command>& CommandRegistry() {
  static std::vector<Command> registry;
  return registry;
}
}  // namespace concepttree::cli

int main(int argc, char** argv) {
  const auto& cmds = AllCommands();
  if (argc < 2 || std::string(argv[1]) == "--help" || std::string(argv[1]) == "-h" ||
      std::string(argv[1]) == "help") {
    PrintOverview(cmds, "");
    return argc < 2 ? 2 : 0;
  }
  const std::string group = argv[1];
  bool group_known = false;
  for (const auto& c : cmds) group_known |= c.group == group;
  if (!group_known) {
    std::fprintf(stderr, "ctree: unknown command group '%s' (see ctree --help)\n", group.c_str());
    return 2;
  }
  // Single-word commands ("ctree train --task T", "ctree explain ID").
  for (const auto& c : cmds) {
    if (c.group != group || !c.name.empty()) continue;
    Args args(argc, argv, 2, c.boolean_flags);
    if (args.help()) {
      std::fputs(c.usage.c_str(), stdout);
      return 0;
    }
    const absl::Status s = c.run(args);
    if (s.ok()) return 0;
    std::fprintf(stderr, "ctree %s: error: %s\n", group.c_str(), std::string(s.message()).c_str());
    return 1;
  }
  if (argc < 3 || std::string(argv[2]) == "--help" || std::string(argv[2]) == "-h") {
    PrintOverview(cmds, group);
    return argc < 3 ? 2 : 0;
  }
  const std::string name = argv[2];
  for (const auto& c : cmds) {
    if (c.group != group || c.name != name) continue;
    Args args(argc, argv, 3, c.boolean_flags);
    if (args.help()) {
      std::fputs(c.usage.c_str(), stdout);
      return 0;
    }
    const absl::Status s = c.run(args);
    if (s.ok()) return 0;
    std::fprintf(stderr, "ctree %s %s: error: %s\n", group.c_str(), name.c_str(), std::string(s.message()).c_str());
    return s.code() == absl::StatusCode::kInvalidArgument && !args.parse_status().ok() ? 2 : 1;
  }
  std::fprintf(stderr, "ctree: unknown command '%s %s' (see ctree %s --help)\n", group.c_str(), name.c_str(), group.c_str());
  return 2;
}
