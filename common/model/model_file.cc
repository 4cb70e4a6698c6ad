#include "common/util/hash.h"
#include "common/model/model_file.h"

#include <cstring>

#include "absl/strings/str_cat.h"
#include "common/util/csv.h"
#include "common/util/status_macros.h"

namespace concepttree::model {
namespace {

constexpr size_t kHeaderSize = 8 + 4 + 8 + 8;

void PutU32(std::string* s, uint32_t v) {
  for (int i = 0; i < 4; ++i) s->push_back(static_cast<char>((v >> (8 * i)) & 0xFF));
}
void PutU64(std::string* s, uint64_t v) {
  for (int i = 0; i < 8; ++i) s->push_back(static_cast<char>((v >> (8 * i)) & 0xFF));
}
uint64_t GetLE(std::string_view s, size_t off, int n) {
  uint64_t v = 0;
  for (int i = 0; i < n; ++i) v |= static_cast<uint64_t>(static_cast<unsigned char>(s[off + i])) << (8 * i);
  return v;
}

}  // namespace


std::string SerializeModelFile(const v1::ModelFile& model) {
  v1::ModelFile copy = model;
  copy.set_format_version(kModelFormatVersion);
  const std::string payload = copy.SerializeAsString();
  std::string out(kModelMagic, sizeof(kModelMagic));
  PutU32(&out, kModelFormatVersion);
  PutU64(&out, payload.size());
  PutU64(&out, util::Fnv1a64(payload));
  out += payload;
  return out;
}

absl::StatusOr<v1::ModelFile> ParseModelFile(std::string_view bytes, std::string_view source_view) {
  const std::string source(source_view.data(), source_view.size());
  if (bytes.size() < sizeof(kModelMagic) || std::memcmp(bytes.data(), kModelMagic, sizeof(kModelMagic)) != 0)
    return absl::InvalidArgumentError(
        absl::StrCat(source, ": not a ConceptTree model file (missing the CTMODEL header)"));
  if (bytes.size() < kHeaderSize)
    return absl::DataLossError(absl::StrCat(source, ": model file is truncated (", bytes.size(),
                                            " bytes, the header alone is ", kHeaderSize, ")"));
  const uint32_t version = static_cast<uint32_t>(GetLE(bytes, 8, 4));
  if (version > static_cast<uint32_t>(kModelFormatVersion))
    return absl::FailedPreconditionError(absl::StrCat(source, ": model file format version ", version,
                                                      " is newer than this build reads (", kModelFormatVersion,
                                                      "); upgrade ctree"));
  if (version == 0) return absl::InvalidArgumentError(absl::StrCat(source, ": model file format version 0 is invalid"));
  const uint64_t length = GetLE(bytes, 12, 8);
  const uint64_t checksum = GetLE(bytes, 20, 8);
  const std::string_view payload = bytes.substr(kHeaderSize);
  if (payload.size() < length)
    return absl::DataLossError(absl::StrCat(source, ": model file is truncated (payload has ", payload.size(),
                                            " of ", length, " bytes)"));
  if (payload.size() > length)
    return absl::DataLossError(
        absl::StrCat(source, ": model file has ", payload.size() - length, " unexpected trailing bytes"));
  if (util::Fnv1a64(payload) != checksum)
    return absl::DataLossError(absl::StrCat(source, ": model file checksum mismatch (the file is corrupt)"));
  v1::ModelFile m;
  if (!m.ParseFromArray(payload.data(), static_cast<int>(payload.size())))
    return absl::DataLossError(absl::StrCat(source, ": model payload is not a valid ModelFile message"));
  if (auto s = ValidateModelFile(m); !s.ok())
    return absl::Status(s.code(), absl::StrCat(source, ": ", s.message()));
  return m;
}

absl::Status WriteModelFile(const std::string& path, const v1::ModelFile& model) {
  RETURN_IF_ERROR(ValidateModelFile(model));
  return util::WriteFile(path, SerializeModelFile(model));
}

absl::StatusOr<v1::ModelFile> ReadModelFile(const std::string& path) {
  ASSIGN_OR_RETURN(std::string bytes, util::ReadFile(path));
  return ParseModelFile(bytes, path);
}

v1::TreeCriterion CriterionToProto(tree::Criterion c) {
  return c == tree::Criterion::kGini ? v1::TREE_CRITERION_GINI : v1::TREE_CRITERION_ENTROPY;
}

v1::ClassWeight ClassWeightToProto(tree::ClassWeight w) {
  return w == tree::ClassWeight::kBalanced ? v1::CLASS_WEIGHT_BALANCED : v1::CLASS_WEIGHT_NONE;
}

void TreeToProto(const tree::TreeModel& t, v1::TreeParams* p) {
  p->Clear();
  p->mutable_children_left()->Add(t.children_left.begin(), t.children_left.end());
  p->mutable_children_right()->Add(t.children_right.begin(), t.children_right.end());
  p->mutable_feature()->Add(t.feature.begin(), t.feature.end());
  p->mutable_threshold()->Add(t.threshold.begin(), t.threshold.end());
  p->mutable_impurity()->Add(t.impurity.begin(), t.impurity.end());
  p->mutable_n_node_samples()->Add(t.n_node_samples.begin(), t.n_node_samples.end());
  p->mutable_weighted_n_node_samples()->Add(t.weighted_n_node_samples.begin(), t.weighted_n_node_samples.end());
  p->mutable_value()->Add(t.value.begin(), t.value.end());
  for (const auto& c : t.classes) p->add_classes(c);
  for (const auto& f : t.feature_names) p->add_feature_names(f);
}

absl::StatusOr<tree::TreeModel> TreeFromProto(const v1::TreeParams& p) {
  tree::TreeModel t;
  t.children_left.assign(p.children_left().begin(), p.children_left().end());
  t.children_right.assign(p.children_right().begin(), p.children_right().end());
  t.feature.assign(p.feature().begin(), p.feature().end());
  t.threshold.assign(p.threshold().begin(), p.threshold().end());
  t.impurity.assign(p.impurity().begin(), p.impurity().end());
  t.n_node_samples.assign(p.n_node_samples().begin(), p.n_node_samples().end());
  t.weighted_n_node_samples.assign(p.weighted_n_node_samples().begin(), p.weighted_n_node_samples().end());
  t.value.assign(p.value().begin(), p.value().end());
  t.classes.assign(p.classes().begin(), p.classes().end());
  t.feature_names.assign(p.feature_names().begin(), p.feature_names().end());
  if (auto s = t.Validate(); !s.ok()) return absl::DataLossError(absl::StrCat("invalid tree: ", s.message()));
  return t;
}

absl::Status ValidateModelFile(const v1::ModelFile& m) {
  if (!m.has_tree()) return absl::InvalidArgumentError("model has no tree");
  ASSIGN_OR_RETURN(tree::TreeModel t, TreeFromProto(m.tree()));
  const int num_concepts = m.concept_set().names_size();
  if (num_concepts > 0) {
    const int expected = m.history() ? 2 * num_concepts : num_concepts;
    if (t.num_features() != expected)
      return absl::DataLossError(absl::StrCat("tree takes ", t.num_features(), " inputs but the concept set has ",
                                              num_concepts, " concepts", m.history() ? " (x2 with history)" : ""));
  }
  if (m.has_concept_layer()) {
    const auto& cl = m.concept_layer();
    if (cl.num_concepts() != num_concepts)
      return absl::DataLossError(absl::StrCat("concept layer has ", cl.num_concepts(),
                                              " concepts but the concept set has ", num_concepts));
    if (cl.feature_dim() <= 0 ||
        cl.weights_size() != static_cast<int64_t>(cl.num_concepts()) * cl.feature_dim() ||
        cl.scale_size() != cl.num_concepts() || cl.offset_size() != cl.num_concepts())
      return absl::DataLossError(absl::StrCat("concept layer arrays do not match its shape ", cl.num_concepts(),
                                              " x ", cl.feature_dim()));
    if (m.encoder().dim() != 0 && m.encoder().dim() != cl.feature_dim())
      return absl::DataLossError(absl::StrCat("encoder dimension ", m.encoder().dim(),
                                              " differs from the concept layer's input ", cl.feature_dim()));
  }
  return absl::OkStatus();
}

}  // namespace concepttree::model
