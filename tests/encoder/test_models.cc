#include "tests/encoder/test_models.h"

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include <unistd.h>

#include "absl/strings/str_format.h"

namespace concepttree::encoder::testing_models {
namespace {

std::string Env(const char* name, const std::string& fallback) {
  const char* v = std::getenv(name);
  return (v != nullptr && *v != '\0') ? std::string(v) : fallback;
}

std::string Python() { return Env("CT_PYTHON", CT_ENCODER_TEST_PYTHON); }

std::string ReadFile(const std::string& path) {
  std::ifstream in(path);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

absl::Status Run(const std::string& command, const std::string& log) {
  const int rc = std::system((command + " >'" + log + "' 2>&1").c_str());
  if (rc != 0) {
    return absl::FailedPreconditionError(absl::StrFormat(
        "command failed (status %d): %s\n--- output ---\n%s", rc, command, ReadFile(log)));
  }
  return absl::OkStatus();
}

}  // namespace

std::string OutputDir() {
  const std::string base = Env("CT_BINARY_DIR", CT_ENCODER_TEST_BINARY_DIR);
  const std::string dir = base + "/test_models/encoder";
  std::filesystem::create_directories(dir);
  return dir;
}

std::string SharedDir() { return Env("CT_SHARED_DIR", CT_ENCODER_TEST_SHARED_DIR); }

std::string UnfoldedIdentityPath() { return OutputDir() + "/identity.onnx"; }

absl::StatusOr<std::string> Make(const std::string& kind) {
  const std::string dir = OutputDir();
  const std::string log = absl::StrFormat("%s/make_%s.%d.log", dir, kind, ::getpid());
  // python3-onnx is a required test dependency: a missing module is an error.
  const absl::Status has_onnx = Run("'" + Python() + "' -c 'import onnx, numpy'", log);
  if (!has_onnx.ok()) {
    std::filesystem::remove(log);
    return absl::FailedPreconditionError(absl::StrFormat(
        "the reference Python '%s' cannot import onnx/numpy; install python3-onnx and "
        "python3-numpy (scripts/setup.sh) or point CT_PYTHON at a Python that has them.\n%s",
        Python(), has_onnx.message()));
  }
  const std::string script = std::string(CT_ENCODER_TEST_DIR) + "/make_test_models.py";
  std::string command = absl::StrFormat("'%s' '%s' %s", Python(), script, kind);
  std::string result;
  if (kind == "tiny_conv") {
    result = dir + "/tiny_conv.onnx";
    command += " --out '" + result + "'";
  } else if (kind == "identity") {
    result = dir + "/identity_folded.onnx";
    command += " --out '" + UnfoldedIdentityPath() + "' --folded-out '" + result + "'";
  } else {
    return absl::InvalidArgumentError("unknown test model kind " + kind);
  }
  const absl::Status made = Run(command, log);
  std::filesystem::remove(log);
  if (!made.ok()) return made;
  return result;
}

float TinyConvWeight(int o, int c, int i, int j) {
  return static_cast<float>(((o * 27 + c * 9 + i * 3 + j) % 7 - 3) / 10.0);
}
float TinyConvBias(int o) { return static_cast<float>(0.05 * (o + 1) - 0.1); }

}  // namespace concepttree::encoder::testing_models
