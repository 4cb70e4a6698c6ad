#include "common/concept/held_out.h"

#include <set>

#include "absl/strings/str_cat.h"
#include "common/util/status_macros.h"

namespace concepttree::concept_layer {

absl::StatusOr<Eigen::MatrixXd> HeldOutConcepts(const Eigen::MatrixXd& features, const std::vector<int>& group_of_row,
                                                const LayerTrainer& train_without) {
  if (static_cast<Eigen::Index>(group_of_row.size()) != features.rows())
    return absl::InvalidArgumentError(absl::StrCat("held-out concepts: ", group_of_row.size(), " group ids for ",
                                                   features.rows(), " feature rows"));
  std::set<int> groups;
  for (size_t i = 0; i < group_of_row.size(); ++i) {
    if (group_of_row[i] < 0)
      return absl::InvalidArgumentError(absl::StrCat("held-out concepts: row ", i, " has group id ", group_of_row[i]));
    groups.insert(group_of_row[i]);
  }
  if (groups.size() < 2)
    return absl::FailedPreconditionError(absl::StrCat(
        "held-out concepts need at least two groups (training episodes), got ", groups.size()));
  Eigen::MatrixXd out;
  for (int g : groups) {
    std::vector<bool> keep(group_of_row.size());
    std::vector<Eigen::Index> held;
    for (size_t i = 0; i < group_of_row.size(); ++i) {
      keep[i] = group_of_row[i] != g;
      if (!keep[i]) held.push_back(static_cast<Eigen::Index>(i));
    }
    ASSIGN_OR_RETURN(ConceptLayer layer, train_without(keep));
    Eigen::MatrixXd rows(static_cast<Eigen::Index>(held.size()), features.cols());
    for (size_t k = 0; k < held.size(); ++k) rows.row(static_cast<Eigen::Index>(k)) = features.row(held[k]);
    ASSIGN_OR_RETURN(Eigen::MatrixXd c, layer.ForwardBatch(rows));
    if (out.size() == 0) out.resize(features.rows(), c.cols());
    if (c.cols() != out.cols())
      return absl::InvalidArgumentError(absl::StrCat("held-out concepts: the layer without group ", g, " has ",
                                                     c.cols(), " concepts, another ", out.cols()));
    for (size_t k = 0; k < held.size(); ++k) out.row(held[k]) = c.row(static_cast<Eigen::Index>(k));
  }
  return out;
}

}  // namespace concepttree::concept_layer
