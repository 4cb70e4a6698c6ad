// The bad-input corpus: every RPC of the seven services (as real processes) gets a set of
// hostile requests built from its own request type by reflection — the empty message, path
// traversal and SQL in every string, a 64 KiB string, negative and extreme numbers, NaN and
// infinities, unknown enum values, long repeated fields, garbage bytes — each field also one
// level deep — and bytes that are not a protobuf. Every answer must be a precise status (OK
// or a client-error code, never UNKNOWN, INTERNAL or UNAVAILABLE; gRPC's own INTERNAL for
// unparseable bytes, which no handler sees, is the one exception), every service must still
// be serving afterwards, and what was stored before is still there.
#include <google/protobuf/descriptor.h>
#include <google/protobuf/message.h>
#include <grpcpp/generic/generic_stub.h>

#include <cmath>
#include <cstdlib>
#include <functional>
#include <future>
#include <limits>
#include <map>
#include <memory>
#include <set>
#include <string>
#include <vector>

#include "common/util/identifier.h"
#include "concepttree/v1/concept.grpc.pb.h"
#include "concepttree/v1/gateway.grpc.pb.h"
#include "concepttree/v1/ingest.grpc.pb.h"
#include "concepttree/v1/labeler.grpc.pb.h"
#include "concepttree/v1/policy.grpc.pb.h"
#include "concepttree/v1/store.grpc.pb.h"
#include "concepttree/v1/trainer.grpc.pb.h"
#include "gmock/gmock.h"
#include "grpc/health/v1/health.grpc.pb.h"
#include "gtest/gtest.h"
#include "services/common/server.h"
#include "tests/services/local_stack.h"

namespace concepttree::services {
namespace {

namespace pb = google::protobuf;
using FieldSetter = std::function<void(pb::Message*, const pb::FieldDescriptor*)>;

// One hostile value per field kind; each mutation is a way to fill every field.
struct Mutation {
  std::string name;
  std::string text;        // string fields
  std::string bytes;       // bytes fields
  int64_t integer;         // int32 / int64 / uint (clamped to the type)
  double real;             // float / double
  int enum_number;         // enum fields (an unknown number is kept by proto3)
  int repeat;              // elements of repeated fields
};

std::vector<Mutation> Mutations() {
  return {
      {"path traversal", "../../../../etc/passwd", std::string("\xff\xd8\xff\x00\x01", 5), -1, -1.0, -1, 1},
      {"sql and control characters", "x'; DROP TABLE episodes; --\n\t\r", std::string(1, '\0'),
       std::numeric_limits<int32_t>::min(), std::nan(""), 999, 3},
      {"long values", std::string(64 << 10, 'a'), std::string(256 << 10, '\x7f'), std::numeric_limits<int64_t>::max(),
       std::numeric_limits<double>::infinity(), 1 << 20, 200},
      {"spaces and unicode", " name with spaces/and/slashes \xc3\xa9\xe2\x9c\x93 ", "", 0, -0.0, 0, 0},
  };
}

void SetScalar(pb::Message* m, const pb::FieldDescriptor* f, const Mutation& mu) {
  const pb::Reflection* r = m->GetReflection();
  using T = pb::FieldDescriptor;
  const bool rep = f->is_repeated();
  switch (f->cpp_type()) {
    case T::CPPTYPE_STRING: {
      const std::string v = f->type() == T::TYPE_BYTES ? mu.bytes : mu.text;
      rep ? r->AddString(m, f, v) : r->SetString(m, f, v);
      break;
    }
    case T::CPPTYPE_INT32: {
      const int32_t v = static_cast<int32_t>(std::clamp<int64_t>(mu.integer, INT32_MIN, INT32_MAX));
      rep ? r->AddInt32(m, f, v) : r->SetInt32(m, f, v);
      break;
    }
    case T::CPPTYPE_INT64:
      rep ? r->AddInt64(m, f, mu.integer) : r->SetInt64(m, f, mu.integer);
      break;
    case T::CPPTYPE_UINT32: {
      const uint32_t v = static_cast<uint32_t>(mu.integer);
      rep ? r->AddUInt32(m, f, v) : r->SetUInt32(m, f, v);
      break;
    }
    case T::CPPTYPE_UINT64:
      rep ? r->AddUInt64(m, f, static_cast<uint64_t>(mu.integer)) : r->SetUInt64(m, f, static_cast<uint64_t>(mu.integer));
      break;
    case T::CPPTYPE_DOUBLE:
      rep ? r->AddDouble(m, f, mu.real) : r->SetDouble(m, f, mu.real);
      break;
    case T::CPPTYPE_FLOAT:
      rep ? r->AddFloat(m, f, static_cast<float>(mu.real)) : r->SetFloat(m, f, static_cast<float>(mu.real));
      break;
    case T::CPPTYPE_BOOL:
      rep ? r->AddBool(m, f, true) : r->SetBool(m, f, true);
      break;
    case T::CPPTYPE_ENUM:
      rep ? r->AddEnumValue(m, f, mu.enum_number) : r->SetEnumValue(m, f, mu.enum_number);
      break;
    case T::CPPTYPE_MESSAGE:
      break;
  }
}

// Fills every field of `m` (messages to `depth` levels) with the mutation's values. Map
// fields and google.protobuf.* messages (timestamps) get one entry / are left alone.
void Fill(pb::Message* m, const Mutation& mu, int depth) {
  const pb::Descriptor* d = m->GetDescriptor();
  const pb::Reflection* r = m->GetReflection();
  for (int i = 0; i < d->field_count(); ++i) {
    const pb::FieldDescriptor* f = d->field(i);
    if (f->containing_oneof() != nullptr && f->index_in_oneof() != 0) continue;  // one member per oneof
    if (f->cpp_type() == pb::FieldDescriptor::CPPTYPE_MESSAGE) {
      if (depth <= 0 || f->message_type()->file()->package() == "google.protobuf") continue;
      const int n = f->is_repeated() ? std::min(mu.repeat, 3) : 1;
      for (int k = 0; k < n; ++k)
        Fill(f->is_repeated() ? r->AddMessage(m, f) : r->MutableMessage(m, f), mu, f->is_map() ? 0 : depth - 1);
      continue;
    }
    const int n = f->is_repeated() ? mu.repeat : 1;
    for (int k = 0; k < n; ++k) SetScalar(m, f, mu);
  }
}

// Sends one serialized message on `method` (any of the four kinds: the wire is the same),
// half-closes, reads at most a few replies, and returns the status.
grpc::Status CallAny(const std::shared_ptr<grpc::Channel>& ch, const std::string& method, const std::string& bytes,
                     int deadline_ms) {
  class Call final : public grpc::ClientBidiReactor<grpc::ByteBuffer, grpc::ByteBuffer> {
   public:
    Call(grpc::GenericStub* stub, grpc::ClientContext* ctx, const std::string& method, const std::string& bytes) {
      grpc::Slice s(bytes);
      request_ = grpc::ByteBuffer(&s, 1);
      stub->PrepareBidiStreamingCall(ctx, method, grpc::StubOptions(), this);
      StartWrite(&request_);
      StartWritesDone();
      StartRead(&reply_);
      StartCall();
    }
    void OnReadDone(bool ok) override {
      if (ok && ++reads_ < 5) StartRead(&reply_);
    }
    void OnDone(const grpc::Status& s) override { done_.set_value(s); }
    grpc::Status Wait() { return done_.get_future().get(); }

   private:
    grpc::ByteBuffer request_, reply_;
    int reads_ = 0;
    std::promise<grpc::Status> done_;
  };
  grpc::GenericStub stub(ch);
  grpc::ClientContext ctx;
  SetDeadline(&ctx, deadline_ms);
  Call call(&stub, &ctx, method, bytes);
  grpc::Status s = call.Wait();
  return s;
}

bool Precise(grpc::StatusCode c) {
  switch (c) {
    case grpc::StatusCode::OK:
    case grpc::StatusCode::INVALID_ARGUMENT:
    case grpc::StatusCode::NOT_FOUND:
    case grpc::StatusCode::FAILED_PRECONDITION:
    case grpc::StatusCode::OUT_OF_RANGE:
    case grpc::StatusCode::ALREADY_EXISTS:
    case grpc::StatusCode::PERMISSION_DENIED:
    case grpc::StatusCode::RESOURCE_EXHAUSTED:
    case grpc::StatusCode::ABORTED:
    case grpc::StatusCode::CANCELLED:
      return true;
    default:
      return false;
  }
}

struct Service {
  std::string name;  // LocalStack's
  const pb::ServiceDescriptor* descriptor;
};

// The seven services, each reached through one of its file's messages (which links the file in).
std::vector<Service> StackServices() {
  std::vector<Service> services;
  for (const auto& [name, file] : std::vector<std::pair<std::string, const pb::FileDescriptor*>>{
           {"store", v1::ListConceptSetsRequest::descriptor()->file()},
           {"concept", v1::InferRequest::descriptor()->file()},
           {"policy", v1::PredictRequest::descriptor()->file()},
           {"ingest", v1::GetLatestFrameRequest::descriptor()->file()},
           {"trainer", v1::StartTrainingRequest::descriptor()->file()},
           {"gateway", v1::RunEpisodeRequest::descriptor()->file()},
           {"labeler", v1::StartLabelingRequest::descriptor()->file()}}) {
    EXPECT_EQ(file->service_count(), 1) << file->name();
    if (file->service_count() == 1) services.push_back({name, file->service(0)});
  }
  return services;
}

// The corpus for one RPC: the empty message, each mutation at the top level and two levels
// deep, and bytes that are not a protobuf.
std::vector<std::pair<std::string, std::string>> HostileRequests(const pb::MethodDescriptor* method) {
  const pb::Message* prototype = pb::MessageFactory::generated_factory()->GetPrototype(method->input_type());
  std::vector<std::pair<std::string, std::string>> requests = {{"empty", ""}};
  for (const Mutation& mu : Mutations())
    for (int depth : {0, 2}) {
      std::unique_ptr<pb::Message> m(prototype->New());
      Fill(m.get(), mu, depth);
      requests.emplace_back(mu.name + (depth ? ", nested" : ""), m->SerializeAsString());
    }
  requests.emplace_back("not a protobuf", std::string("\x0a\xff\xff\xff\xff\x0f garbage"));  // 14 bytes
  return requests;
}

TEST(BadInput, EveryRpcAnswersHostileRequestsPreciselyAndNothingStoredIsLost) {
  auto stack = testing::LocalStack::Start({"store", "concept", "policy", "ingest", "trainer", "gateway", "labeler"});
  ASSERT_TRUE(stack.ok()) << stack.status();
  const std::vector<Service> services = StackServices();
  ASSERT_EQ(services.size(), 7u);
  // Something stored before the corpus runs.
  auto store = v1::StoreService::NewStub(MakeChannel((*stack)->Address("store")));
  {
    v1::PutConceptSetRequest put;
    put.mutable_concept_set()->set_task("heat-bread");
    put.mutable_concept_set()->add_concepts()->set_name("microwave_door_open");
    grpc::ClientContext ctx;
    SetDeadline(&ctx, 5000);
    v1::PutConceptSetResponse out;
    ASSERT_TRUE(store->PutConceptSet(&ctx, put, &out).ok());
  }
  // Streams that wait for events by design end at the deadline; that is their answer.
  const std::set<std::string> waits = {"WatchEpisode", "WatchJob", "WatchLabeling", "ControllerSession", "StreamFrames"};
  int cases = 0;
  std::map<grpc::StatusCode, int> codes;
  for (const Service& svc : services) {
    const auto channel = MakeChannel((*stack)->Address(svc.name));
    for (int i = 0; i < svc.descriptor->method_count(); ++i) {
      const pb::MethodDescriptor* method = svc.descriptor->method(i);
      const std::string path = "/" + svc.descriptor->full_name() + "/" + method->name();
      const auto requests = HostileRequests(method);
      for (const auto& [what, bytes] : requests) {
        const grpc::Status s = CallAny(channel, path, bytes, waits.count(method->name()) ? 1500 : 10000);
        ++cases;
        ++codes[s.error_code()];
        if (s.ok() && std::getenv("CT_BAD_INPUT_LIST_OK")) std::printf("OK %s (%s)\n", path.c_str(), what.c_str());
        // Bytes that do not parse never reach a handler: gRPC itself answers INTERNAL.
        const bool unparsed = what == "not a protobuf" && s.error_code() == grpc::StatusCode::INTERNAL;
        const bool ok = Precise(s.error_code()) || unparsed ||
                        (waits.count(method->name()) && s.error_code() == grpc::StatusCode::DEADLINE_EXCEEDED);
        EXPECT_TRUE(ok) << path << " (" << what << "): " << s.error_code() << " " << s.error_message();
        EXPECT_LE(s.error_message().size(), 1100u) << path << ": an answer's message is bounded";
      }
    }
  }
  EXPECT_GE(cases, 600);
  for (const auto& [code, n] : codes) std::printf("status %d: %d cases\n", static_cast<int>(code), n);
  // Every service still serves, and the concept set is still there.
  for (const Service& svc : services) {
    EXPECT_TRUE((*stack)->Running(svc.name)) << svc.name << " died:\n" << (*stack)->Log(svc.name);
    auto health = grpc::health::v1::Health::NewStub(MakeChannel((*stack)->Address(svc.name)));
    grpc::ClientContext ctx;
    SetDeadline(&ctx, 3000);
    grpc::health::v1::HealthCheckRequest req;
    grpc::health::v1::HealthCheckResponse resp;
    EXPECT_TRUE(health->Check(&ctx, req, &resp).ok()) << svc.name;
    EXPECT_EQ(resp.status(), grpc::health::v1::HealthCheckResponse::SERVING) << svc.name;
  }
  // No hostile id was stored: every episode the store holds has a well-formed id.
  {
    v1::ListEpisodesRequest le;
    v1::ListEpisodesResponse eps;
    grpc::ClientContext lctx;
    SetDeadline(&lctx, 5000);
    ASSERT_TRUE(store->ListEpisodes(&lctx, le, &eps).ok());
    for (const auto& e : eps.episodes()) EXPECT_TRUE(util::CheckIdentifier("id", e.episode_id()).ok()) << e.episode_id();
  }
  v1::ListConceptSetsRequest list;
  list.set_task("heat-bread");
  v1::ListConceptSetsResponse sets;
  grpc::ClientContext ctx;
  SetDeadline(&ctx, 5000);
  ASSERT_TRUE(store->ListConceptSets(&ctx, list, &sets).ok());
  bool found = false;
  for (const auto& cs : sets.concept_sets())
    for (const auto& c : cs.concepts()) found = found || c.name() == "microwave_door_open";
  EXPECT_TRUE(found) << sets.DebugString();
}

}  // namespace
}  // namespace concepttree::services
