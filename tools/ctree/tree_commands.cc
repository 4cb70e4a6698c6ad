// ctree tree fit | predict | export | explain | intervene | diagnose
#include <cstdio>
#include <ctime>
#include <iostream>

#include <cmath>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "common/model/model_file.h"
#include "common/tree/csv_dataset.h"
#include "common/tree/diagnosis.h"
#include "common/tree/export.h"
#include "common/tree/history.h"
#include "common/tree/tree_learner.h"
#include "common/util/csv.h"
#include "common/util/status_macros.h"
#include "nlohmann/json.hpp"
#include "tools/ctree/command.h"

namespace concepttree::cli {
namespace {

using tree::Branch;
using tree::DecisionPath;
using tree::TreeModel;

struct LoadedModel {
  v1::ModelFile file;
  TreeModel tree;
};

absl::StatusOr<LoadedModel> LoadModel(Args& a) {
  ASSIGN_OR_RETURN(std::string path, a.Required("model"));
  LoadedModel m;
  ASSIGN_OR_RETURN(m.file, model::ReadModelFile(path));
  ASSIGN_OR_RETURN(m.tree, model::TreeFromProto(m.file.tree()));
  return m;
}

std::string LabelColumn(const LoadedModel& m) {
  return m.file.training().label_column().empty() ? "skill" : m.file.training().label_column();
}

absl::Status Fit(Args& a) {
  ASSIGN_OR_RETURN(std::string data, a.Required("data"));
  ASSIGN_OR_RETURN(std::string out, a.Required("out"));
  const std::string label = a.Get("label", "skill");
  tree::TreeOptions opt;
  ASSIGN_OR_RETURN(opt.max_depth, a.Int("max-depth", 7));
  if (opt.max_depth < 0) return absl::InvalidArgumentError("--max-depth must be >= 0 (0 = unlimited)");
  ASSIGN_OR_RETURN(opt.criterion, tree::ParseCriterion(a.Get("criterion", "entropy")));
  ASSIGN_OR_RETURN(opt.class_weight, tree::ParseClassWeight(a.Get("class-weight", "balanced")));
  ASSIGN_OR_RETURN(int seed, a.Int("seed", 0));
  if (seed < 0) return absl::InvalidArgumentError("--seed must be >= 0");
  opt.random_state = static_cast<uint32_t>(seed);
  const bool history = a.Bool("history");
  RETURN_IF_ERROR(a.CheckAllUsed());

  ASSIGN_OR_RETURN(tree::TrainingSet ts, tree::LoadTrainingCsv(data, label));
  ASSIGN_OR_RETURN(TreeModel t, tree::FitDecisionTree(ts, opt));
  v1::ModelFile mf;
  model::TreeToProto(t, mf.mutable_tree());
  mf.set_history(history);
  if (history) {
    if (t.num_features() % 2 != 0)
      return absl::InvalidArgumentError(
          absl::StrCat("--history needs an even number of columns ([c_{t-1}, c_t]); ", data, " has ", t.num_features()));
    for (int i = t.num_features() / 2; i < t.num_features(); ++i) mf.mutable_concept_set()->add_names(t.feature_names[i]);
  } else {
    for (const auto& n : t.feature_names) mf.mutable_concept_set()->add_names(n);
  }
  auto* tr = mf.mutable_training();
  tr->set_max_depth(opt.max_depth);
  tr->set_criterion(model::CriterionToProto(opt.criterion));
  tr->set_class_weight(model::ClassWeightToProto(opt.class_weight));
  tr->set_seed(opt.random_state);
  tr->set_num_tree_rows(ts.num_rows());
  tr->set_created_unix_s(std::time(nullptr));
  tr->set_writer("ctree 0.1.0");
  tr->set_label_column(label);
  RETURN_IF_ERROR(model::WriteModelFile(out, mf));
  std::fprintf(stderr, "fitted %d nodes (%d leaves, depth %d) on %lld rows x %d features, %d classes -> %s\n",
               t.num_nodes(), t.num_leaves(), t.max_depth(), static_cast<long long>(ts.num_rows()), t.num_features(),
               t.num_classes(), out.c_str());
  return absl::OkStatus();
}

absl::Status Predict(Args& a) {
  ASSIGN_OR_RETURN(LoadedModel m, LoadModel(a));
  ASSIGN_OR_RETURN(std::string data, a.Required("data"));
  RETURN_IF_ERROR(a.CheckAllUsed());
  ASSIGN_OR_RETURN(tree::FeatureRows x, tree::LoadFeatureCsv(data, m.tree.feature_names, LabelColumn(m)));
  std::string out;
  for (const auto& row : x.rows) absl::StrAppend(&out, m.tree.classes[m.tree.Predict(row)], "\n");
  std::fwrite(out.data(), 1, out.size(), stdout);
  return absl::OkStatus();
}

absl::Status Export(Args& a) {
  ASSIGN_OR_RETURN(LoadedModel m, LoadModel(a));
  const std::string format = a.Get("format", "text");
  const std::string out = a.Get("out", "");
  ASSIGN_OR_RETURN(int decimals, a.Int("decimals", format == "text" ? 2 : 3));
  RETURN_IF_ERROR(a.CheckAllUsed());
  std::string text;
  if (format == "text") {
    tree::TextExportOptions o;
    o.decimals = decimals;
    text = tree::ExportText(m.tree, o);
  } else if (format == "dot") {
    tree::DotExportOptions o;
    o.decimals = decimals;
    text = tree::ExportDot(m.tree, o);
    if (!out.empty() && !out.ends_with(".dot")) return tree::RenderDot(text, out);
  } else if (format == "json") {
    text = tree::ExportJson(m.tree);
  } else {
    return absl::InvalidArgumentError(absl::StrCat("unknown --format '", format, "' (text, dot or json)"));
  }
  if (out.empty()) {
    std::fwrite(text.data(), 1, text.size(), stdout);
    return absl::OkStatus();
  }
  return util::WriteFile(out, text);
}

absl::StatusOr<std::vector<double>> SelectRow(Args& a, const LoadedModel& m, std::string* expected_label) {
  ASSIGN_OR_RETURN(std::string data, a.Required("data"));
  ASSIGN_OR_RETURN(int row, a.Int("row", 0));
  ASSIGN_OR_RETURN(tree::FeatureRows x, tree::LoadFeatureCsv(data, m.tree.feature_names, LabelColumn(m)));
  if (row < 0 || row >= static_cast<int>(x.rows.size()))
    return absl::OutOfRangeError(
        absl::StrCat("--row ", row, " is out of range: ", data, " has ", x.rows.size(), " data rows (0-based)"));
  if (expected_label && !x.labels.empty()) *expected_label = x.labels[row];
  return x.rows[row];
}

std::string BranchWord(Branch b) { return b == Branch::kLeft ? "false" : "true"; }

std::string FormatPath(const TreeModel& t, const DecisionPath& p) {
  std::string s;
  for (const auto& st : p.steps)
    absl::StrAppend(&s, absl::StrFormat("  node %3d  %-32s = %.4f %s %.4f  -> %s\n", st.node, st.feature_name, st.value,
                                        st.branch == Branch::kLeft ? "<=" : "> ", st.threshold, BranchWord(st.branch)));
  const int k = t.num_classes();
  double sum = 0;
  for (int c = 0; c < k; ++c) sum += t.value[static_cast<size_t>(p.leaf) * k + c];
  const double prob = sum > 0 ? t.value[static_cast<size_t>(p.leaf) * k + p.predicted_class] / sum : 0;
  absl::StrAppend(&s, absl::StrFormat("  leaf %3d  => %s   (leaf purity %.3f, smallest margin %.4f)\n", p.leaf,
                                      t.classes[p.predicted_class], prob, p.steps.empty() ? 0.0 : p.min_margin));
  return s;
}

nlohmann::ordered_json PathJson(const TreeModel& t, const DecisionPath& p) {
  nlohmann::ordered_json j;
  j["skill"] = t.classes[p.predicted_class];
  j["leaf"] = p.leaf;
  j["min_margin"] = p.steps.empty() ? 0.0 : p.min_margin;
  auto steps = nlohmann::ordered_json::array();
  for (const auto& st : p.steps)
    steps.push_back({{"node", st.node},
                     {"feature", st.feature},
                     {"concept", st.feature_name},
                     {"threshold", st.threshold},
                     {"value", st.value},
                     {"branch", st.branch == Branch::kLeft ? "left" : "right"}});
  j["path"] = steps;
  return j;
}

absl::Status Explain(Args& a) {
  ASSIGN_OR_RETURN(LoadedModel m, LoadModel(a));
  const bool json = a.Bool("json");
  ASSIGN_OR_RETURN(std::vector<double> row, SelectRow(a, m, nullptr));
  RETURN_IF_ERROR(a.CheckAllUsed());
  const DecisionPath p = m.tree.Path(row);
  if (json) {
    std::cout << PathJson(m.tree, p).dump(2) << "\n";
  } else {
    std::cout << "decision: " << m.tree.classes[p.predicted_class] << "\n" << FormatPath(m.tree, p);
  }
  return absl::OkStatus();
}

absl::Status Intervene(Args& a) {
  ASSIGN_OR_RETURN(LoadedModel m, LoadModel(a));
  const bool json = a.Bool("json");
  const std::vector<std::string> sets = a.All("set");
  ASSIGN_OR_RETURN(std::vector<double> row, SelectRow(a, m, nullptr));
  RETURN_IF_ERROR(a.CheckAllUsed());
  if (sets.empty()) return absl::InvalidArgumentError("give at least one --set concept=value");
  ASSIGN_OR_RETURN(auto edits, tree::ParseEdits(m.tree, sets));
  ASSIGN_OR_RETURN(tree::Intervention iv, tree::Intervene(m.tree, row, edits));
  if (json) {
    nlohmann::ordered_json j;
    j["before"] = PathJson(m.tree, iv.before);
    j["after"] = PathJson(m.tree, iv.after);
    std::cout << j.dump(2) << "\n";
  } else {
    std::cout << "before: " << m.tree.classes[iv.before.predicted_class] << "\n" << FormatPath(m.tree, iv.before);
    std::cout << "after:  " << m.tree.classes[iv.after.predicted_class] << "\n" << FormatPath(m.tree, iv.after);
  }
  return absl::OkStatus();
}

absl::Status Diagnose(Args& a) {
  ASSIGN_OR_RETURN(LoadedModel m, LoadModel(a));
  const bool json = a.Bool("json");
  std::string expected = a.Get("expected", "");
  std::string label;
  ASSIGN_OR_RETURN(std::vector<double> row, SelectRow(a, m, &label));
  RETURN_IF_ERROR(a.CheckAllUsed());
  if (expected.empty()) expected = label;
  if (expected.empty())
    return absl::InvalidArgumentError("give --expected SKILL (the data has no label column to take it from)");
  const int num_concepts = m.file.concept_set().names_size();
  ASSIGN_OR_RETURN(tree::Diagnosis d, tree::Diagnose(m.tree, row, expected, m.file.history(), num_concepts));
  ASSIGN_OR_RETURN(tree::Intervention iv, tree::Intervene(m.tree, row, d.edits));
  std::string sets;
  for (const tree::ConceptEdit& e : d.edits)
    absl::StrAppend(&sets, " --set ", m.tree.feature_names[e.feature], "=", absl::StrFormat("%.9g", e.value));
  const std::string concept_name = num_concepts > 0 && d.concept_ref.concept_index < num_concepts
                                       ? m.file.concept_set().names(d.concept_ref.concept_index)
                                       : d.feature_name;
  if (json) {
    nlohmann::ordered_json j;
    j["predicted"] = m.tree.classes[d.error_path.predicted_class];
    j["expected"] = expected;
    j["divergent_node"] = d.divergent_node;
    j["shared_prefix"] = d.shared_prefix;
    j["target_leaf"] = d.target_leaf;
    j["feature"] = d.feature_name;
    j["concept"] = concept_name;
    j["copy"] = d.concept_ref.is_history ? "history" : "current";
    j["threshold"] = d.threshold;
    j["value"] = d.value;
    j["required_branch"] = d.required == Branch::kLeft ? "left" : "right";
    j["suggested_value"] = d.suggested_value;
    j["lower_bound"] = std::isfinite(d.lower) ? nlohmann::ordered_json(d.lower) : nlohmann::ordered_json(nullptr);
    j["upper_bound"] = std::isfinite(d.upper) ? nlohmann::ordered_json(d.upper) : nlohmann::ordered_json(nullptr);
    nlohmann::ordered_json edits = nlohmann::ordered_json::array();
    for (const tree::ConceptEdit& e : d.edits) edits.push_back({{"feature", m.tree.feature_names[e.feature]}, {"value", e.value}});
    j["edits"] = edits;
    j["single_edit"] = d.single_edit;
    j["after_edit"] = PathJson(m.tree, iv.after);
    std::cout << j.dump(2) << "\n";
    return absl::OkStatus();
  }
  std::cout << "predicted " << m.tree.classes[d.error_path.predicted_class] << ", expected " << expected << "\n"
            << FormatPath(m.tree, d.error_path)
            << absl::StrFormat(
                   "divergent node %d (shared prefix %d nodes, nearest '%s' leaf %d):\n"
                   "  concept %s (%s copy) = %.4f, threshold %.4f: the path went %s, the correct path needs %s "
                   "and allows (%g, %g]\n%s"
                   "  suggested edit:%s\n",
                   d.divergent_node, d.shared_prefix, expected, d.target_leaf, concept_name,
                   d.concept_ref.is_history ? "history c_{t-1}" : "current c_t", d.value, d.threshold,
                   BranchWord(d.taken), BranchWord(d.required), d.lower, d.upper,
                   d.single_edit ? "" : "  no single-concept edit reaches that path: the other concepts it needs are edited too\n",
                   sets)
            << "after the edit: " << m.tree.classes[iv.after.predicted_class] << "\n"
            << FormatPath(m.tree, iv.after);
  return absl::OkStatus();
}

}  // namespace

std::vector<Command> TreeCommands() {
  return {
      {"tree", "fit", "fit a decision tree on a CSV (scikit-learn-identical)",
       "usage: ctree tree fit --data train.csv --out model.pb [--label skill] [--max-depth 7]\n"
       "                      [--criterion entropy|gini] [--class-weight balanced|none] [--seed 0] [--history]\n"
       "  CSV with a header row (RFC 4180 quoting); every column but the label is a float feature.\n"
       "  --max-depth 0 means unlimited. --history marks the columns as [c_{t-1}, c_t] (first half history).\n"
       "  The tree is node for node the one sklearn 1.2.1 DecisionTreeClassifier grows with the same settings.\n",
       {"history"}, Fit},
      {"tree", "predict", "predict one label per CSV row",
       "usage: ctree tree predict --model model.pb --data test.csv\n"
       "  Prints one predicted label per line, in row order. Columns are matched by name; the\n"
       "  training label column, if present, is ignored.\n",
       {}, Predict},
      {"tree", "export", "export the tree as text, Graphviz DOT or JSON",
       "usage: ctree tree export --model model.pb --format text|dot|json [--out FILE] [--decimals N]\n"
       "  text: sklearn's export_text. dot: Graphviz with concept names; with --out x.svg|x.png|x.pdf it is\n"
       "  rendered through the `dot` program. json: {features, classes, nodes[id, feature, threshold, left,\n"
       "  right, value]} with node ids in sklearn's order.\n",
       {}, Export},
      {"tree", "explain", "show the decision path of one CSV row",
       "usage: ctree tree explain --model model.pb --data data.csv [--row N] [--json]\n"
       "  --row is the 0-based index of the data row (after the header).\n",
       {"json"}, Explain},
      {"tree", "intervene", "edit concept values of a row and show the new path",
       "usage: ctree tree intervene --model model.pb --data data.csv --row N --set concept=value [--set ...] [--json]\n",
       {"json"}, Intervene},
      {"tree", "diagnose", "find the concept that sent a wrong decision off the correct path",
       "usage: ctree tree diagnose --model model.pb --data data.csv --row N [--expected SKILL] [--json]\n"
       "  Without --expected, the row's label column is the expected skill. Reports the nearest leaf that\n"
       "  predicts it (longest shared prefix), the divergent node, its concept (current or history copy),\n"
       "  a suggested edit and the path after that edit (paper App. F).\n",
       {"json"}, Diagnose},
  };
}

CT_REGISTER_COMMANDS(TreeCommands);

}  // namespace concepttree::cli
