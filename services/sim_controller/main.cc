// sim_controller: a simulated Panda controller and side camera. Speaks the gateway's
// controller protocol against the simulated kitchen and streams the rendered frames to
// the ingest service, so the whole loop runs without a robot.
#include <signal.h>
#include <unistd.h>

#include <atomic>
#include <cstdio>
#include <thread>

#include "absl/flags/flag.h"
#include "absl/flags/parse.h"
#include "absl/flags/usage.h"
#include "services/common/config.h"
#include "services/common/security_flags.h"
#include "services/common/server.h"
#include "services/sim_controller/camera_streamer.h"
#include "services/sim_controller/controller_client.h"
#include "services/sim_controller/sim_cell.h"
#include "services/sim_controller/sim_labeler.h"

ABSL_FLAG(std::string, gateway, "", "gateway address (default 127.0.0.1:50056)");
ABSL_FLAG(std::string, ingest, "", "ingest service address (default 127.0.0.1:50051)");
ABSL_FLAG(std::string, store, "",
          "store service address: in record mode, serve the simulated VLM's answers about the stored window "
          "frames at --vlm_listen (empty: no simulated VLM)");
ABSL_FLAG(std::string, vlm_listen, "127.0.0.1:50058",
          "with --store: where the simulated VLM's OpenAI-compatible endpoint listens (HOST:PORT; port 0: any)");
ABSL_FLAG(std::string, robot, "panda-1", "robot id to register");
ABSL_FLAG(std::string, camera, "side", "camera id of the streamed frames");
ABSL_FLAG(std::string, task, "heat-bread", "task whose kitchen is simulated");
ABSL_FLAG(uint64_t, seed, 0, "scene seed (an EpisodeBegin with a seed overrides it)");
ABSL_FLAG(std::string, split, "test", "variation split: train or test");
ABSL_FLAG(double, fps, 10, "frame rate of skill windows (10 = real time; larger for tests)");
ABSL_FLAG(double, idle_fps, 2, "camera rate between skills (0: none)");
ABSL_FLAG(std::string, encoding, "jpeg", "frame encoding on the wire: jpeg, png or raw");
ABSL_FLAG(int, jpeg_quality, 90, "JPEG quality");
ABSL_FLAG(int, heartbeat_ms, 500, "controller heartbeat interval");
ABSL_FLAG(std::string, fault, "none", "inject a fault: none, slow_skill, drop_stream, abort_skill, silent");
ABSL_FLAG(int, fault_step, 0, "episode step the fault hits (-1: every step)");
ABSL_FLAG(double, slow_factor, 20, "slow_skill: how many times slower the window plays");
ABSL_FLAG(bool, reconnect, true, "reconnect to the gateway after a session ends");
ABSL_FLAG(std::string, labeler_identity, "labeler",
          "with --tls_dir: the certificate (role service) the simulated VLM reads stored frames with");

// Long by design: the controller's flags, read and checked in one list.
int main(int argc, char** argv) {
  namespace cs = concepttree::services;
  namespace sc = concepttree::simctl;
  absl::SetProgramUsageMessage(
      "sim_controller --gateway 127.0.0.1:50056 --ingest 127.0.0.1:50051 --robot panda-1 --task heat-bread "
      "[--seed N --split test --fps 10 --fault abort_skill --fault_step 2]");
  absl::ParseCommandLine(argc, argv);
  cs::BlockTerminationSignals();
  auto log = [](const std::string& fields) { cs::LogLine("sim_controller", fields); };
  auto fail = [](const absl::Status& s) {
    std::fprintf(stderr, "sim_controller: %s\n", std::string(s.message()).c_str());
    return 2;
  };
  auto split = concepttree::sim::ParseSplit(absl::GetFlag(FLAGS_split));
  if (!split.ok()) return fail(split.status());
  auto encoding = sc::ParseFrameEncoding(absl::GetFlag(FLAGS_encoding));
  if (!encoding.ok()) return fail(encoding.status());
  auto fault = sc::ParseFault(absl::GetFlag(FLAGS_fault), absl::GetFlag(FLAGS_fault_step));
  if (!fault.ok()) return fail(fault.status());
  fault->slow_factor = absl::GetFlag(FLAGS_slow_factor);
  // With --tls_dir: the robot's certificate (--identity, default the robot id) for the gateway
  // and ingest, the labeler's own for the store.
  auto robot_security = cs::ClientSecurityFromFlags(absl::GetFlag(FLAGS_robot));
  if (!robot_security.ok()) return fail(robot_security.status());
  cs::SetClientSecurity(*robot_security);
  auto labeler_security = cs::ClientSecurityFromFlags(absl::GetFlag(FLAGS_labeler_identity), /*use_identity_flag=*/false);
  if (!absl::GetFlag(FLAGS_store).empty() && !labeler_security.ok()) return fail(labeler_security.status());

  sc::CameraStreamerOptions co;
  co.ingest_address = cs::PeerAddress(absl::GetFlag(FLAGS_ingest), "", cs::kDefaultIngest);
  co.robot_id = absl::GetFlag(FLAGS_robot);
  co.camera_id = absl::GetFlag(FLAGS_camera);
  co.format.encoding = *encoding;
  co.format.jpeg_quality = absl::GetFlag(FLAGS_jpeg_quality);
  // About two seconds of frames, at most 32 (raw 1280x720 frames are 2.7 MB each).
  co.queue_depth = static_cast<size_t>(std::clamp(2 * absl::GetFlag(FLAGS_fps), 8.0, 32.0));
  co.log = log;
  sc::CameraStreamer camera(co);

  sc::SimCellOptions so;
  so.task = absl::GetFlag(FLAGS_task);
  so.split = *split;
  so.seed = absl::GetFlag(FLAGS_seed);
  so.fps = absl::GetFlag(FLAGS_fps);
  so.idle_fps = absl::GetFlag(FLAGS_idle_fps);
  so.fault = *fault;
  auto cell = sc::SimCell::Create(so, [&camera](sc::CameraFrame f) { camera.Push(std::move(f)); });
  if (!cell.ok()) return fail(cell.status());
  (*cell)->StartIdleCamera();

  sc::ControllerClientOptions cl;
  cl.gateway_address = cs::PeerAddress(absl::GetFlag(FLAGS_gateway), "", cs::kDefaultGateway);
  cl.robot_id = absl::GetFlag(FLAGS_robot);
  cl.heartbeat_ms = std::max(10, absl::GetFlag(FLAGS_heartbeat_ms));
  cl.reconnect = absl::GetFlag(FLAGS_reconnect);
  cl.log = log;
  // Record mode through the camera path: the simulated VLM answers, over its OpenAI-compatible
  // endpoint, about each stored window's first frame; the labeler service asks it.
  std::unique_ptr<sc::LabelingBackend> labeler;
  std::unique_ptr<sc::SimVlmEndpoint> vlm;
  std::atomic<sc::LabelingBackend*> answering{nullptr};  // read by the endpoint's threads
  sc::RobotBackend* backend = cell->get();
  if (!absl::GetFlag(FLAGS_store).empty()) {
    auto started = sc::SimVlmEndpoint::Start(absl::GetFlag(FLAGS_vlm_listen), concepttree::sim::AnnotatorOptions{}.id,
                                             log, [&answering] {
                                               sc::LabelingBackend* l = answering.load();
                                               return l != nullptr ? l->pending_windows() : 0;
                                             });
    if (!started.ok()) return fail(started.status());
    vlm = *std::move(started);
    labeler = std::make_unique<sc::LabelingBackend>(
        cell->get(), concepttree::v1::StoreService::NewStub(cs::MakeChannel(absl::GetFlag(FLAGS_store), *labeler_security)),
        vlm.get(), log);
    answering = labeler.get();
    backend = labeler.get();
    log("\"event\":\"vlm_endpoint\",\"base_url\":\"" + vlm->base_url() + "\"");
  }
  sc::ControllerClient client(cl, backend);
  log("\"event\":\"started\",\"description\":\"" + (*cell)->Description() + "\"");

  std::atomic<bool> signalled{false};
  std::thread signals([&client, &signalled] {
    cs::WaitForTerminationSignal();
    signalled = true;
    client.Stop();
  });
  const absl::Status last = client.Run();
  // Run returned without a signal (--reconnect=false): release the signal thread.
  if (!signalled) kill(getpid(), SIGTERM);
  signals.join();
  (*cell)->StopIdleCamera();
  if (vlm) vlm->Stop();  // no handler asks the labeler any more
  labeler.reset();      // finishes the queued windows (their answers are no longer served)
  vlm.reset();
  camera.Stop();
  log("\"event\":\"stopped\",\"frames_sent\":" + std::to_string(camera.sent()) +
      ",\"frames_dropped\":" + std::to_string(camera.dropped()));
  return last.ok() || last.code() == absl::StatusCode::kCancelled ? 0 : 1;
}
