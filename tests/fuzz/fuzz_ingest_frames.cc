// Ingest's camera input on arbitrary bytes: each input is one StreamFramesRequest on the wire
// (what a camera or a controller streams), accepted into one IngestEngine that lives across
// inputs (so sequence checks and the latest-frame table meet earlier frames) and whose
// persist step only counts. Then the latest frame of the robot is read back. A frame that
// parsed and was accepted must come back by Latest.
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>

#include "services/ingest/ingest_core.h"
#include "tests/fuzz/request_fuzzing.h"

namespace {

namespace v1 = concepttree::v1;
using concepttree::services::IngestEngine;

IngestEngine& Engine() {
  static IngestEngine* engine = [] {
    concepttree::services::IngestOptions options;
    options.persist_untagged = true;
    return new IngestEngine(options, [](const v1::Frame& f) -> absl::StatusOr<v1::Frame> { return f; });
  }();
  return *engine;
}

}  // namespace

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  concepttree::fuzzing::SilenceProtobufLogs();
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  v1::StreamFramesRequest request;
  if (!request.ParseFromArray(data, static_cast<int>(size))) return 0;
  static concepttree::services::StreamCursor cursor;
  const v1::Frame& frame = request.frame();
  const absl::Status accepted = Engine().Accept(frame, cursor);
  if (accepted.ok()) {
    const auto latest = Engine().Latest(frame.robot_id(), frame.camera_id(), 0, 0);
    if (!latest.ok()) {
      std::fprintf(stderr, "fuzz_ingest_frames: an accepted frame has no latest frame: %s\n",
                   std::string(latest.status().message()).c_str());
      std::abort();
    }
  }
  return 0;
}
