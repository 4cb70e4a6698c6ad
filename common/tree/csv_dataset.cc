#include "common/tree/csv_dataset.h"

#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "common/util/csv.h"
#include "common/util/status_macros.h"

namespace concepttree::tree {

absl::StatusOr<TrainingSet> LoadTrainingCsv(const std::string& path, const std::string& label_column) {
  ASSIGN_OR_RETURN(util::CsvTable t, util::ReadCsvFile(path));
  const int label = t.ColumnIndex(label_column);
  if (label < 0)
    return absl::InvalidArgumentError(absl::StrCat(path, ":1: unknown column '", label_column,
                                                   "' (columns: ", absl::StrJoin(t.header, ", "), ")"));
  if (t.rows.empty()) return absl::InvalidArgumentError(absl::StrCat(path, ": no data rows after the header"));
  TrainingSet ts;
  for (int c = 0; c < static_cast<int>(t.header.size()); ++c)
    if (c != label) ts.feature_names.push_back(t.header[c]);
  if (ts.feature_names.empty())
    return absl::InvalidArgumentError(absl::StrCat(path, ":1: no feature columns besides '", label_column, "'"));
  ts.values.reserve(t.rows.size() * ts.feature_names.size());
  for (size_t r = 0; r < t.rows.size(); ++r) {
    for (int c = 0; c < static_cast<int>(t.header.size()); ++c) {
      if (c == label) continue;
      ASSIGN_OR_RETURN(double v, util::ParseCsvNumber(t, r, c));
      ts.values.push_back(v);
    }
    if (t.rows[r][label].empty())
      return absl::InvalidArgumentError(
          absl::StrCat(path, ":", t.row_lines[r], ": column '", label_column, "': empty label"));
    ts.labels.push_back(t.rows[r][label]);
  }
  return ts;
}

absl::StatusOr<FeatureRows> LoadFeatureCsv(const std::string& path, const std::vector<std::string>& names,
                                           const std::string& label_column) {
  ASSIGN_OR_RETURN(util::CsvTable t, util::ReadCsvFile(path));
  std::vector<int> col_of(names.size(), -1);
  const int label = label_column.empty() ? -1 : t.ColumnIndex(label_column);
  for (int c = 0; c < static_cast<int>(t.header.size()); ++c) {
    if (c == label) continue;
    bool found = false;
    for (size_t f = 0; f < names.size(); ++f) {
      if (names[f] == t.header[c]) {
        col_of[f] = c;
        found = true;
        break;
      }
    }
    if (!found)
      return absl::InvalidArgumentError(absl::StrCat(path, ":1: unknown column '", t.header[c],
                                                     "' (the model's inputs are: ", absl::StrJoin(names, ", "), ")"));
  }
  for (size_t f = 0; f < names.size(); ++f)
    if (col_of[f] < 0)
      return absl::InvalidArgumentError(absl::StrCat(path, ":1: missing column '", names[f], "' that the model needs"));
  FeatureRows out;
  for (size_t r = 0; r < t.rows.size(); ++r) {
    std::vector<double> row(names.size());
    for (size_t f = 0; f < names.size(); ++f) {
      ASSIGN_OR_RETURN(row[f], util::ParseCsvNumber(t, r, col_of[f]));
    }
    out.rows.push_back(std::move(row));
    if (label >= 0) out.labels.push_back(t.rows[r][label]);
    out.lines.push_back(t.row_lines[r]);
  }
  return out;
}

}  // namespace concepttree::tree
