// Test helper: writes the small ONNX models of make_test_models.py with the
// reference Python ($CT_PYTHON, Debian's /usr/bin/python3 + python3-onnx)
// into $CT_BINARY_DIR/test_models/encoder/ and returns their paths.
//
// Usage:
//   absl::StatusOr<std::string> path = testing_models::Make("tiny_conv");
//   ASSERT_TRUE(path.ok()) << path.status();   // fails (never skips) without python3-onnx
//
// Thread-safety: call from one thread; files are written atomically, so
// concurrent test processes are fine.
#pragma once

#include <string>

#include "absl/status/statusor.h"

namespace concepttree::encoder::testing_models {

// kind: "tiny_conv" (-> tiny_conv.onnx) or "identity" (-> identity.onnx and,
// returned, identity_folded.onnx). Unfolded identity path: UnfoldedIdentityPath().
absl::StatusOr<std::string> Make(const std::string& kind);
std::string UnfoldedIdentityPath();

// Directory for generated files: $CT_BINARY_DIR/test_models/encoder.
std::string OutputDir();

// $CT_SHARED_DIR (optional pretrained assets), else the configured default.
std::string SharedDir();

// The formula make_test_models.py uses for the tiny Conv (4 filters, 3x3, 3
// input channels, pad 1): W[o][c][i][j] and bias[o].
float TinyConvWeight(int o, int c, int i, int j);
float TinyConvBias(int o);

}  // namespace concepttree::encoder::testing_models
