#include "services/common/server.h"
#include "services/common/rpc.h"

#include <csignal>
#include <chrono>
#include <cstdio>
#include <ctime>
#include <mutex>

#include <grpcpp/ext/proto_server_reflection_plugin.h>
#include <grpcpp/health_check_service_interface.h>
#include <grpcpp/support/server_interceptor.h>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "common/util/elapsed.h"

namespace concepttree::services {
namespace {

std::string JsonEscape(const std::string& s) {
  std::string o;
  for (char c : s) {
    if (c == '"' || c == '\\') {
      o.push_back('\\');
      o.push_back(c);
    } else if (static_cast<unsigned char>(c) < 0x20) {
      o += absl::StrFormat("\\u%04x", c);
    } else {
      o.push_back(c);
    }
  }
  return o;
}

// Logs method, status code and latency of every call.
class LoggingInterceptor : public grpc::experimental::Interceptor {
 public:
  LoggingInterceptor(grpc::experimental::ServerRpcInfo* info, std::string service)
      : method_(info->method()), service_(std::move(service)), start_(std::chrono::steady_clock::now()) {}
  void Intercept(grpc::experimental::InterceptorBatchMethods* m) override {
    if (m->QueryInterceptionHookPoint(grpc::experimental::InterceptionHookPoints::PRE_SEND_STATUS)) {
      const grpc::Status st = m->GetSendStatus();
      const double ms =
          util::MillisecondsSince(start_);
      std::string fields = absl::StrFormat("\"method\":\"%s\",\"code\":%d,\"latency_ms\":%.3f", JsonEscape(method_),
                                           static_cast<int>(st.error_code()), ms);
      if (!st.ok()) absl::StrAppend(&fields, ",\"error\":\"", JsonEscape(st.error_message()), "\"");
      LogLine(service_, fields);
    }
    m->Proceed();
  }

 private:
  std::string method_;
  std::string service_;
  std::chrono::steady_clock::time_point start_;
};

class LoggingInterceptorFactory : public grpc::experimental::ServerInterceptorFactoryInterface {
 public:
  explicit LoggingInterceptorFactory(std::string service) : service_(std::move(service)) {}
  grpc::experimental::Interceptor* CreateServerInterceptor(grpc::experimental::ServerRpcInfo* info) override {
    // Health checks and reflection would flood the log.
    const std::string m = info->method();
    if (m.rfind("/grpc.", 0) == 0) return nullptr;
    return new LoggingInterceptor(info, service_);
  }

 private:
  std::string service_;
};

}  // namespace

void LogLine(const std::string& service, const std::string& fields) {
  static std::mutex mu;
  const auto now = std::chrono::system_clock::now();
  const double ts = std::chrono::duration<double>(now.time_since_epoch()).count();
  const std::string line = absl::StrFormat("{\"ts\":%.3f,\"service\":\"%s\",%s}\n", ts, JsonEscape(service), fields);
  std::lock_guard<std::mutex> lock(mu);
  std::fputs(line.c_str(), stderr);
}

absl::StatusOr<std::unique_ptr<ServiceHost>> ServiceHost::BuildAndStart(const ServerOptions& options,
                                                                       const std::vector<grpc::Service*>& services) {
  grpc::EnableDefaultHealthCheckService(true);
  grpc::reflection::InitProtoReflectionServerBuilderPlugin();
  std::unique_ptr<ServiceHost> host(new ServiceHost);
  host->options_ = options;
  grpc::ServerBuilder b;
  b.AddListeningPort(options.listen_address, ServerCredentialsFor(options.security, options.name), &host->port_);
  b.SetMaxReceiveMessageSize(options.max_message_bytes);
  b.SetMaxSendMessageSize(options.max_message_bytes);
  b.AddChannelArgument(GRPC_ARG_KEEPALIVE_TIME_MS, options.keepalive_time_ms);
  b.AddChannelArgument(GRPC_ARG_KEEPALIVE_TIMEOUT_MS, options.keepalive_timeout_ms);
  b.AddChannelArgument(GRPC_ARG_KEEPALIVE_PERMIT_WITHOUT_CALLS, 1);
  b.AddChannelArgument(GRPC_ARG_HTTP2_MIN_RECV_PING_INTERVAL_WITHOUT_DATA_MS, 5000);
  b.AddChannelArgument(GRPC_ARG_HTTP2_MAX_PING_STRIKES, 0);
  for (auto* s : services) b.RegisterService(s);
  if (options.log_requests) {
    std::vector<std::unique_ptr<grpc::experimental::ServerInterceptorFactoryInterface>> f;
    f.push_back(std::make_unique<LoggingInterceptorFactory>(options.name));
    b.experimental().SetInterceptorCreators(std::move(f));
  }
  host->server_ = b.BuildAndStart();
  if (!host->server_ || host->port_ == 0)
    return absl::UnavailableError(
        absl::StrCat(options.name, ": cannot listen on ", options.listen_address, " (address in use or invalid?)"));
  auto* health = host->server_->GetHealthCheckService();
  if (health) {
    health->SetServingStatus(true);
    for (const auto& n : options.health_names) health->SetServingStatus(n, true);
  }
  LogLine(options.name, absl::StrFormat("\"event\":\"listening\",\"address\":\"%s\",\"tls\":%s",
                                       JsonEscape(host->address()), options.security.tls ? "true" : "false"));
  return host;
}

ServiceHost::~ServiceHost() { Shutdown(); }

std::string ServiceHost::address() const {
  const std::string& a = options_.listen_address;
  const size_t colon = a.rfind(':');
  return absl::StrCat(colon == std::string::npos ? a : a.substr(0, colon), ":", port_);
}

void ServiceHost::Shutdown() {
  if (shut_down_.exchange(true) || !server_) return;
  if (auto* health = server_->GetHealthCheckService()) health->SetServingStatus(false);
  server_->Shutdown(std::chrono::system_clock::now() + std::chrono::milliseconds(options_.shutdown_grace_ms));
  server_->Wait();
  LogLine(options_.name, "\"event\":\"stopped\"");
}

void BlockTerminationSignals() {
  sigset_t set;
  sigemptyset(&set);
  sigaddset(&set, SIGTERM);
  sigaddset(&set, SIGINT);
  pthread_sigmask(SIG_BLOCK, &set, nullptr);
}

int WaitForTerminationSignal() {
  sigset_t set;
  sigemptyset(&set);
  sigaddset(&set, SIGTERM);
  sigaddset(&set, SIGINT);
  int sig = 0;
  sigwait(&set, &sig);
  return sig;
}

int ServiceHost::RunUntilSignal(const std::function<void()>& before_shutdown) {
  const int sig = WaitForTerminationSignal();
  LogLine(options_.name, absl::StrFormat("\"event\":\"signal\",\"signal\":%d", sig));
  if (before_shutdown) before_shutdown();
  Shutdown();
  return 0;
}

grpc::Status ToGrpcStatus(const absl::Status& s) {
  if (s.ok()) return grpc::Status::OK;
  std::string msg(s.message());
  if (msg.size() > 1024) msg = msg.substr(0, 1021) + "...";
  return grpc::Status(static_cast<grpc::StatusCode>(static_cast<int>(s.code())), msg);
}

absl::Status FromGrpcStatus(const grpc::Status& s, const std::string& what) {
  if (s.ok()) return absl::OkStatus();
  std::string msg = s.error_message();
  if (s.error_code() == grpc::StatusCode::DEADLINE_EXCEEDED) msg = "deadline exceeded" + (msg.empty() ? "" : ": " + msg);
  if (s.error_code() == grpc::StatusCode::UNAVAILABLE) msg = "service unavailable (is it running, and does it need TLS certificates: --tls-dir?): " + msg;
  return absl::Status(static_cast<absl::StatusCode>(static_cast<int>(s.error_code())), absl::StrCat(what, ": ", msg));
}

std::shared_ptr<grpc::Channel> MakeChannel(const std::string& address, int max_message_bytes) {
  return MakeChannel(address, ClientSecurity(), max_message_bytes);
}

std::shared_ptr<grpc::Channel> MakeChannel(const std::string& address, const Security& security,
                                           int max_message_bytes) {
  grpc::ChannelArguments args;
  args.SetMaxReceiveMessageSize(max_message_bytes);
  args.SetMaxSendMessageSize(max_message_bytes);
  args.SetInt(GRPC_ARG_KEEPALIVE_TIME_MS, 20000);
  args.SetInt(GRPC_ARG_KEEPALIVE_TIMEOUT_MS, 10000);
  // "dns:///name:port" names every replica behind a headless Service (Kubernetes): spread the
  // calls over all of them. A plain host:port keeps gRPC's default (pick_first).
  if (address.rfind("dns:///", 0) == 0) args.SetLoadBalancingPolicyName("round_robin");
  return grpc::CreateCustomChannel(address, ChannelCredentialsFor(security), args);
}

void SetDeadline(grpc::ClientContext* ctx, int ms) {
  ctx->set_deadline(std::chrono::system_clock::now() + std::chrono::milliseconds(ms));
}

}  // namespace concepttree::services

namespace concepttree::services {
int64_t NowUnixNanos() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::system_clock::now().time_since_epoch())
      .count();
}
}  // namespace concepttree::services
