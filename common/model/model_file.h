// The ConceptTree model file: concepttree.v1.ModelFile behind a small header.
//
//   File layout:  "CTMODEL\0" | format version (u32 LE) | payload length (u64 LE)
//                 | FNV-1a-64 of payload (u64 LE) | payload (serialized ModelFile)
//
// The header makes a truncated, foreign or newer-version file fail with an error that
// says which, instead of a protobuf parse that silently reads half a model.
//
//   concepttree::v1::ModelFile m;
//   TreeToProto(tree, m.mutable_tree());
//   RETURN_IF_ERROR(WriteModelFile("model.pb", m));
//   ASSIGN_OR_RETURN(concepttree::v1::ModelFile back, ReadModelFile("model.pb"));
//   ASSIGN_OR_RETURN(tree::TreeModel t, TreeFromProto(back.tree()));
//
// Thread-safety: pure functions.
#pragma once

#include <string>
#include <string_view>

#include "absl/status/statusor.h"
#include "common/tree/tree_learner.h"
#include "common/tree/tree_model.h"
#include "concepttree/v1/model.pb.h"

namespace concepttree::model {

inline constexpr int kModelFormatVersion = 1;
inline constexpr char kModelMagic[8] = {'C', 'T', 'M', 'O', 'D', 'E', 'L', '\0'};

std::string SerializeModelFile(const v1::ModelFile& model);
// `source` names the file in error messages.
absl::StatusOr<v1::ModelFile> ParseModelFile(std::string_view bytes, std::string_view source = "<bytes>");

absl::Status WriteModelFile(const std::string& path, const v1::ModelFile& model);
absl::StatusOr<v1::ModelFile> ReadModelFile(const std::string& path);

void TreeToProto(const tree::TreeModel& tree, v1::TreeParams* out);
// The learner's options as TrainingMetadata records them.
v1::TreeCriterion CriterionToProto(tree::Criterion c);
v1::ClassWeight ClassWeightToProto(tree::ClassWeight w);
// Validates the arrays (lengths, child ids, features) before returning the model.
absl::StatusOr<tree::TreeModel> TreeFromProto(const v1::TreeParams& p);

// Consistency of the whole file: tree valid; with a concept layer, its shape matches
// the concept set and the tree's inputs (M or 2M with history).
absl::Status ValidateModelFile(const v1::ModelFile& m);


}  // namespace concepttree::model
