// The API's shape rule (docs/API.md): every RPC `Foo` takes its own `FooRequest` and
// returns its own `FooResponse` (streamed or not), and no two RPCs share a message; shared
// records (Frame, Decision, EpisodeReport, …) travel inside them as fields. A new RPC that
// takes a record directly, or reuses another RPC's message, fails here.
#include <map>
#include <set>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "concepttree/v1/concept.grpc.pb.h"
#include "concepttree/v1/gateway.grpc.pb.h"
#include "concepttree/v1/ingest.grpc.pb.h"
#include "concepttree/v1/labeler.grpc.pb.h"
#include "concepttree/v1/policy.grpc.pb.h"
#include "concepttree/v1/store.grpc.pb.h"
#include "concepttree/v1/trainer.grpc.pb.h"

namespace concepttree {
namespace {

namespace v1 = concepttree::v1;
using google::protobuf::MethodDescriptor;
using google::protobuf::ServiceDescriptor;

// Each service's file, reached through one of its messages (which also links it in).
std::vector<const ServiceDescriptor*> Services() {
  std::vector<const ServiceDescriptor*> out;
  for (const auto* file : {v1::InferRequest::descriptor()->file(), v1::RunEpisodeRequest::descriptor()->file(),
                           v1::GetLatestFrameRequest::descriptor()->file(), v1::PredictRequest::descriptor()->file(),
                           v1::GetFrameRequest::descriptor()->file(), v1::StartTrainingRequest::descriptor()->file(),
                           v1::StartLabelingRequest::descriptor()->file()}) {
    EXPECT_EQ(file->service_count(), 1) << file->name();
    for (int i = 0; i < file->service_count(); ++i) out.push_back(file->service(i));
  }
  return out;
}

TEST(ProtoShape, EveryRpcHasItsOwnRequestAndResponse) {
  std::map<std::string, std::string> used_by;  // message full name -> the method using it
  int methods = 0;
  for (const ServiceDescriptor* svc : Services()) {
    for (int i = 0; i < svc->method_count(); ++i) {
      const MethodDescriptor* m = svc->method(i);
      ++methods;
      EXPECT_EQ(m->input_type()->name(), m->name() + "Request") << m->full_name();
      EXPECT_EQ(m->output_type()->name(), m->name() + "Response") << m->full_name();
      for (const auto* type : {m->input_type(), m->output_type()}) {
        const auto [it, fresh] = used_by.emplace(type->full_name(), m->full_name());
        EXPECT_TRUE(fresh) << type->full_name() << " is used by " << it->second << " and " << m->full_name();
      }
    }
  }
  EXPECT_EQ(methods, 77);
}

// Method names are unique across the services, so each request name says which RPC it is for
// without a service prefix.
TEST(ProtoShape, MethodNamesAreUniqueAcrossServices) {
  std::map<std::string, std::string> seen;
  for (const ServiceDescriptor* svc : Services()) {
    for (int i = 0; i < svc->method_count(); ++i) {
      const auto [it, fresh] = seen.emplace(svc->method(i)->name(), svc->name());
      EXPECT_TRUE(fresh) << svc->method(i)->name() << " is in " << it->second << " and " << svc->name();
    }
  }
}

}  // namespace
}  // namespace concepttree
