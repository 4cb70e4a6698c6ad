// The encoder's one identity: what a model file records of the encoder its features came
// from (v1::EncoderInfo: kind, version, dimension, and for ONNX the file's SHA-256, input
// sides, layer, pooling, normalisation and int8 dequantisation), and the encoder rebuilt from
// that record on any machine that holds the ONNX file.
//
//   v1::EncoderInfo info = DescribeEncoder(*enc, spec);                   // at training
//   ASSIGN_OR_RETURN(auto enc, EncoderForModel(info, {"/var/lib/concepttree/models"}));
//
// An ONNX file is found by its bytes, not its path: the recorded model_path when that file
// has the recorded SHA-256, else the first *.onnx file in `model_dirs` that has it. So a
// model trained on one machine runs on another that keeps the same file anywhere in its
// model directories, and a different file at the old path is never used.
//
// Thread-safety: pure functions (they read files).
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "common/encoder/encoder.h"
#include "concepttree/v1/model.pb.h"

namespace concepttree::pipeline {

// What a model file records of `enc`, built from `spec` (the inverse of EncoderForModel).
// For ONNX it reads the model file to hash it; an unreadable file leaves model_sha256 empty.
v1::EncoderInfo DescribeEncoder(const encoder::Encoder& enc, const encoder::EncoderSpec& spec);

// The ONNX file a record names (see above). NOT_FOUND names the SHA-256 and every place
// looked in; a record without a hash (older files) returns its model_path unchecked.
absl::StatusOr<std::string> FindOnnxModel(const v1::EncoderInfo& info, const std::vector<std::string>& model_dirs);

// The encoder a model file records. FAILED_PRECONDITION when this build's encoder has
// another version than the model was trained with, or another dimension; FindOnnxModel's
// errors for an ONNX file that is not here.
absl::StatusOr<std::unique_ptr<encoder::Encoder>> EncoderForModel(const v1::EncoderInfo& info,
                                                                   const std::vector<std::string>& model_dirs = {});

}  // namespace concepttree::pipeline
