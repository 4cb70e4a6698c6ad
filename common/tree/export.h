// Exports of a TreeModel: scikit-learn's export_text, Graphviz DOT, and JSON; rendering
// DOT to SVG/PNG through the `dot` program when it is installed.
//
//   std::string text = ExportText(model);            // == sklearn.tree.export_text(...)
//   std::string dot  = ExportDot(model);
//   RETURN_IF_ERROR(RenderDot(dot, "tree.svg"));     // format from the extension
//
// Thread-safety: pure functions; RenderDot runs a child process.
#pragma once

#include <string>

#include "absl/status/status.h"
#include "common/tree/tree_model.h"

namespace concepttree::tree {

struct TextExportOptions {
  int max_depth = 10;  // sklearn's default truncation
  int spacing = 3;
  int decimals = 2;
  bool show_weights = false;
};

// Byte-identical to sklearn 1.2.1 `export_text(clf, feature_names=model.feature_names)`.
std::string ExportText(const TreeModel& model, const TextExportOptions& options = {});

struct DotExportOptions {
  int decimals = 3;
  bool show_samples = true;
  // Highlight these node ids (e.g. one decision path) in the drawing.
  std::vector<int> highlight_nodes;
};
std::string ExportDot(const TreeModel& model, const DotExportOptions& options = {});

// {"features": [...], "classes": [...], "nodes": [{"id", "feature" (-1 at a leaf),
//  "threshold", "left", "right", "value": [...]}]} with node ids in sklearn's order.
std::string ExportJson(const TreeModel& model);

// Renders DOT to `out_path` (svg, png or pdf by extension) with Graphviz `dot`.
// FailedPrecondition when `dot` is not installed.
absl::Status RenderDot(const std::string& dot, const std::string& out_path);

}  // namespace concepttree::tree
