// Loading tree data from CSV: a header row, float feature columns and one label column.
//
//   ASSIGN_OR_RETURN(TrainingSet ts, LoadTrainingCsv("train.csv", "skill"));
//   ASSIGN_OR_RETURN(FeatureRows x, LoadFeatureCsv("test.csv", model.feature_names, "skill"));
//
// Every error names the file, the line and the column. Thread-safety: pure functions.
#pragma once

#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "common/tree/tree_learner.h"

namespace concepttree::tree {

// Every column but `label_column` is a float feature.
absl::StatusOr<TrainingSet> LoadTrainingCsv(const std::string& path, const std::string& label_column);

struct FeatureRows {
  std::vector<std::vector<double>> rows;  // in the model's feature order
  std::vector<std::string> labels;        // the label column if present, else empty
  std::vector<int> lines;                 // file line of each row
};

// Columns are matched by name to `feature_names`; `label_column` (if present) is kept
// aside; any other column is an error.
absl::StatusOr<FeatureRows> LoadFeatureCsv(const std::string& path, const std::vector<std::string>& feature_names,
                                           const std::string& label_column);

}  // namespace concepttree::tree
