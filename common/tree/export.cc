#include "common/tree/export.h"

#include <sys/wait.h>

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <functional>
#include <unistd.h>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_replace.h"
#include "common/util/csv.h"
#include "common/util/status_macros.h"
#include "nlohmann/json.hpp"

namespace concepttree::tree {
namespace {

int SubtreeDepth(const TreeModel& m, int node) {
  if (m.is_leaf(node)) return 1;
  return 1 + std::max(SubtreeDepth(m, m.children_left[node]), SubtreeDepth(m, m.children_right[node]));
}

std::string Fixed(double v, int decimals) { return absl::StrFormat("%.*f", decimals, v); }

std::string DotEscape(std::string_view s) {
  return absl::StrReplaceAll(absl::string_view(s.data(), s.size()), {{"\\", "\\\\"}, {"\"", "\\\""}, {"\n", "\\n"}});
}

}  // namespace

std::string ExportText(const TreeModel& m, const TextExportOptions& o) {
  std::string out;
  const int k = m.num_classes();
  std::function<void(int, int)> rec = [&](int node, int depth) {
    std::string indent;
    for (int d = 0; d < depth; ++d) {
      indent.push_back('|');
      indent.append(o.spacing, ' ');
    }
    indent.resize(indent.size() - o.spacing);
    indent.append(o.spacing, '-');
    // With a single class sklearn prints the argmax index instead of the class name.
    const std::string class_name = k == 1 ? "0" : m.classes[m.LeafClass(node)];
    auto add_leaf = [&]() {
      std::string val;
      if (o.show_weights) {
        val = "[";
        for (int c = 0; c < k; ++c) {
          if (c) val += ", ";
          val += Fixed(m.value[static_cast<size_t>(node) * k + c], o.decimals);
        }
        val += "]";
        absl::StrAppend(&out, indent, " weights: ", val, " class: ", class_name, "\n");
      } else {
        absl::StrAppend(&out, indent, " class: ", class_name, "\n");
      }
    };
    if (depth <= o.max_depth + 1) {
      if (!m.is_leaf(node)) {
        const std::string& name = m.feature_names[m.feature[node]];
        const std::string thr = Fixed(m.threshold[node], o.decimals);
        absl::StrAppend(&out, indent, " ", name, " <= ", thr, "\n");
        rec(m.children_left[node], depth + 1);
        absl::StrAppend(&out, indent, " ", name, " >  ", thr, "\n");
        rec(m.children_right[node], depth + 1);
      } else {
        add_leaf();
      }
    } else {
      const int sd = SubtreeDepth(m, node);
      if (sd == 1) {
        add_leaf();
      } else {
        absl::StrAppend(&out, indent, " truncated branch of depth ", sd, "\n");
      }
    }
  };
  rec(0, 1);
  return out;
}

std::string ExportDot(const TreeModel& m, const DotExportOptions& o) {
  std::string out =
      "digraph ConceptTree {\n"
      "  graph [rankdir=TB, fontname=\"Helvetica\"];\n"
      "  node [shape=box, style=\"rounded,filled\", fontname=\"Helvetica\", fontsize=11];\n"
      "  edge [fontname=\"Helvetica\", fontsize=10];\n";
  const int k = m.num_classes();
  auto highlighted = [&](int n) {
    return std::find(o.highlight_nodes.begin(), o.highlight_nodes.end(), n) != o.highlight_nodes.end();
  };
  for (int n = 0; n < m.num_nodes(); ++n) {
    std::string label;
    std::string fill;
    if (m.is_leaf(n)) {
      label = m.classes[m.LeafClass(n)];
      fill = "#d9f2d9";
    } else {
      label = absl::StrCat(m.feature_names[m.feature[n]], " <= ", Fixed(m.threshold[n], o.decimals));
      fill = "#e8eef7";
    }
    if (o.show_samples) absl::StrAppend(&label, "\nsamples = ", m.n_node_samples[n]);
    if (m.is_leaf(n) && k > 1) {
      double sum = 0;
      for (int c = 0; c < k; ++c) sum += m.value[static_cast<size_t>(n) * k + c];
      const double p = sum > 0 ? m.value[static_cast<size_t>(n) * k + m.LeafClass(n)] / sum : 0;
      absl::StrAppend(&label, "\np = ", Fixed(p, 2));
    }
    absl::StrAppend(&out, "  n", n, " [label=\"", DotEscape(label), "\", fillcolor=\"", fill, "\"",
                    highlighted(n) ? ", penwidth=3, color=\"#d62728\"" : "", "];\n");
  }
  for (int n = 0; n < m.num_nodes(); ++n) {
    if (m.is_leaf(n)) continue;
    const int l = m.children_left[n], r = m.children_right[n];
    absl::StrAppend(&out, "  n", n, " -> n", l, " [label=\"false\"",
                    highlighted(n) && highlighted(l) ? ", penwidth=3, color=\"#d62728\"" : "", "];\n");
    absl::StrAppend(&out, "  n", n, " -> n", r, " [label=\"true\"",
                    highlighted(n) && highlighted(r) ? ", penwidth=3, color=\"#d62728\"" : "", "];\n");
  }
  out += "}\n";
  return out;
}

std::string ExportJson(const TreeModel& m) {
  nlohmann::ordered_json j;
  j["features"] = m.feature_names;
  j["classes"] = m.classes;
  nlohmann::ordered_json nodes = nlohmann::ordered_json::array();
  const int k = m.num_classes();
  for (int n = 0; n < m.num_nodes(); ++n) {
    nlohmann::ordered_json node;
    node["id"] = n;
    node["feature"] = m.is_leaf(n) ? -1 : m.feature[n];
    node["threshold"] = m.threshold[n];
    node["left"] = m.children_left[n];
    node["right"] = m.children_right[n];
    node["value"] = std::vector<double>(m.value.begin() + static_cast<long>(n) * k,
                                        m.value.begin() + static_cast<long>(n + 1) * k);
    node["impurity"] = m.impurity[n];
    node["samples"] = m.n_node_samples[n];
    nodes.push_back(std::move(node));
  }
  j["nodes"] = std::move(nodes);
  return j.dump(2) + "\n";
}

absl::Status RenderDot(const std::string& dot, const std::string& out_path) {
  const std::string ext = std::filesystem::path(out_path).extension().string();
  std::string fmt;
  if (ext == ".svg") {
    fmt = "-Tsvg";
  } else if (ext == ".png") {
    fmt = "-Tpng";
  } else if (ext == ".pdf") {
    fmt = "-Tpdf";
  } else {
    return absl::InvalidArgumentError(
        absl::StrCat("cannot render to '", out_path, "': use a .svg, .png or .pdf file name"));
  }
  const std::string dot_path = out_path + ".dot.tmp";
  RETURN_IF_ERROR(util::WriteFile(dot_path, dot));
  // fork + exec (no shell): file names are passed as they are.
  const std::string out_flag = "-o" + out_path;
  const pid_t pid = fork();
  if (pid < 0) return absl::InternalError("fork failed while running Graphviz dot");
  if (pid == 0) {
    const char* argv[] = {"dot", fmt.c_str(), out_flag.c_str(), dot_path.c_str(), nullptr};
    execvp("dot", const_cast<char* const*>(argv));
    _exit(127);
  }
  int status = 0;
  waitpid(pid, &status, 0);
  std::remove(dot_path.c_str());
  if (WIFEXITED(status) && WEXITSTATUS(status) == 127)
    return absl::FailedPreconditionError("Graphviz 'dot' is not installed (apt-get install graphviz)");
  if (!WIFEXITED(status) || WEXITSTATUS(status) != 0)
    return absl::InternalError(absl::StrCat("dot failed rendering '", out_path, "'"));
  return absl::OkStatus();
}

}  // namespace concepttree::tree
