// The gateway's operator RPCs on arbitrary bytes: the first byte picks one of its unary RPCs,
// the rest is its request on the wire, handed to GatewayServiceImpl's handler in-process
// over a GatewayCore whose peers are the tests' fakes (tests/gateway/gateway_fakes.h) and
// with no controller connected, so an episode that is asked for cannot reach a robot. The
// e-stop latch and its reset see every input in turn. The controller stream and WatchEpisode
// need a live call and are left to the gateway tests and bad_input_test. Beyond ASan / UBSan
// findings, INTERNAL, UNKNOWN or DATA_LOSS to a request that parsed is a finding (abort).
#include <cstddef>
#include <cstdint>
#include <vector>

#include "services/gateway/gateway_service.h"
#include "tests/fuzz/request_fuzzing.h"
#include "tests/gateway/gateway_fakes.h"

namespace {

namespace fuzzing = concepttree::fuzzing;
using concepttree::services::GatewayServiceImpl;

GatewayServiceImpl& Service() {
  static GatewayServiceImpl* impl = [] {
    static concepttree::services::testing::FakePeers peers;
    concepttree::services::GatewayOptions options;
    options.heartbeat_ms = 20;
    options.frame_wait_ms = 50;
    options.observation_timeout_ms = 50;
    options.cancel_grace_ms = 20;
    static concepttree::services::GatewayCore core(options, peers.Make());
    return new GatewayServiceImpl(&core);
  }();
  return *impl;
}

#define CT_UNARY(Method) CT_FUZZ_UNARY(Service(), Method)

// The first input byte modulo their count picks one (seeds name the index).
const std::vector<fuzzing::Handler>& Handlers() {
  static const std::vector<fuzzing::Handler> h = {
      CT_UNARY(GetResult), CT_UNARY(RunEpisode), CT_UNARY(GetRunReport), CT_UNARY(AbortEpisode),
      CT_UNARY(Step),      CT_UNARY(Approve),    CT_UNARY(Override),     CT_UNARY(Pause),
      CT_UNARY(Resume),    CT_UNARY(EStop),      CT_UNARY(ResetEStop),   CT_UNARY(ListRobots)};
  return h;
}

}  // namespace

CT_FUZZ_REQUEST_ENTRY("fuzz_gateway_requests", Handlers)
