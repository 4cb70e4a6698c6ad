// Diagnosis and intervention on a decision (paper App. F, "Additional Intervention
// Case Study").
//
// For a wrong prediction: among the leaves that predict the expected skill, take the
// one whose root-to-leaf path shares the longest prefix with the erroneous path (ties:
// the lowest node id); the last shared node is the divergent node, and its concept
// (current or history copy) is the intervention target. Intervention edits concept
// values and recomputes the path without touching the model.
//
//   ASSIGN_OR_RETURN(Diagnosis d, Diagnose(model, x, "move(mango, fridge)", /*history=*/true, M));
//   ASSIGN_OR_RETURN(Intervention iv, Intervene(model, x, {{d.feature, d.suggested_value}}));
//
// Thread-safety: pure functions.
#pragma once

#include <span>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "common/tree/history.h"
#include "common/tree/tree_model.h"

namespace concepttree::tree {

struct Diagnosis {
  DecisionPath error_path;
  int expected_class = 0;
  int target_leaf = 0;                // nearest leaf that predicts the expected class
  std::vector<int> target_path_nodes;  // root .. target_leaf
  int shared_prefix = 0;              // LCP in nodes, root included
  int divergent_node = 0;             // last shared node
  int feature = 0;
  std::string feature_name;
  ConceptRef concept_ref;             // concept index, current or history copy
  double threshold = 0;
  double value = 0;                   // the sample's value at the divergent node
  Branch taken = Branch::kLeft;       // the erroneous branch
  Branch required = Branch::kRight;   // the branch towards the target leaf
  double suggested_value = 0;         // a value on the required side (0 or 1 for concepts)
};

// FailedPrecondition if the model already predicts `expected`; NotFound if no leaf
// predicts it; InvalidArgument for a bad row or an unknown class.
absl::StatusOr<Diagnosis> Diagnose(const TreeModel& model, std::span<const double> row, std::string_view expected,
                                   bool history, int num_concepts);

struct ConceptEdit {
  int feature = 0;
  double value = 0;
};

struct Intervention {
  std::vector<double> edited_row;
  DecisionPath before;
  DecisionPath after;
};

absl::StatusOr<Intervention> Intervene(const TreeModel& model, std::span<const double> row,
                                       const std::vector<ConceptEdit>& edits);

// Parses "name=value" edits against the model's feature names.
absl::StatusOr<std::vector<ConceptEdit>> ParseEdits(const TreeModel& model, const std::vector<std::string>& specs);

// Root-to-node list of node ids.
std::vector<int> NodePath(const TreeModel& model, int node);

}  // namespace concepttree::tree
