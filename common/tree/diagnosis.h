// Diagnosis and intervention on a decision (paper App. F, "Additional Intervention
// Case Study").
//
// For a wrong prediction: among the leaves that predict the expected skill, take the
// one whose root-to-leaf path shares the longest prefix with the erroneous path (ties:
// the fewest concept edits to reach it, then the lowest node id); the last shared node is
// the divergent node, and its concept (current or history copy) is the intervention
// target. The suggested edit puts that concept inside the interval (lower, upper] that
// every node of the target path constrains it to (0 or 1 where the interval holds one,
// else a value inside it), so the edited input reaches the target leaf, not just the other
// side of one threshold. When other concepts on the target path are also on the wrong
// side, no single-concept edit reaches it: `edits` then lists each of them too, and
// `single_edit` is false. Applying `edits` always reaches the target leaf (checked).
// Intervention edits concept values and recomputes the path without touching the model.
//
//   ASSIGN_OR_RETURN(Diagnosis d, Diagnose(model, x, "move(mango, fridge)", /*history=*/true, M));
//   ASSIGN_OR_RETURN(Intervention iv, Intervene(model, x, d.edits));  // iv.after.leaf == d.target_leaf
//
// Thread-safety: pure functions.
#pragma once

#include <span>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "common/tree/history.h"
#include "common/tree/path_region.h"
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
  // The divergent feature's interval on the target path: lower < x <= upper (±infinity
  // where the path leaves it unbounded).
  double lower = 0, upper = 0;
  double suggested_value = 0;         // inside (lower, upper]: 0 or 1 where it can, else inside
  std::vector<ConceptEdit> edits;     // the divergent feature first, then any other the path needs
  bool single_edit = true;            // edits.size() == 1
};

// FailedPrecondition if the model already predicts `expected`; NotFound if no leaf
// predicts it (or none can be reached); InvalidArgument for a bad row or an unknown class.
absl::StatusOr<Diagnosis> Diagnose(const TreeModel& model, std::span<const double> row, std::string_view expected,
                                   bool history, int num_concepts);

struct Intervention {
  std::vector<double> edited_row;
  DecisionPath before;
  DecisionPath after;
};

absl::StatusOr<Intervention> Intervene(const TreeModel& model, std::span<const double> row,
                                       const std::vector<ConceptEdit>& edits);

// Parses "name=value" edits against the model's feature names.
absl::StatusOr<std::vector<ConceptEdit>> ParseEdits(const TreeModel& model, const std::vector<std::string>& specs);

}  // namespace concepttree::tree
