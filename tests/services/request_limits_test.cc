// Per-RPC request size limits (services/common/request_limits.h): every larger limit names a
// real request message and fits under the server's receive limit, and a real store refuses a
// 2 MiB GetEpisodeRequest with RESOURCE_EXHAUSTED naming the type and its limit, while a
// 2 MiB PutFrameRequest gets past the size check to the image check. Nothing is stored.
#include <google/protobuf/descriptor.h>

#include <string>

#include "concepttree/v1/concept.pb.h"
#include "concepttree/v1/gateway.pb.h"
#include "concepttree/v1/ingest.pb.h"
#include "concepttree/v1/labeler.pb.h"
#include "concepttree/v1/policy.pb.h"
#include "concepttree/v1/store.grpc.pb.h"
#include "concepttree/v1/trainer.pb.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "services/common/request_limits.h"
#include "services/common/server.h"
#include "tests/services/local_stack.h"

namespace concepttree::services {
namespace {

using ::testing::HasSubstr;

TEST(RequestLimits, EveryLargerLimitNamesARequestAndFitsTheServer) {
  // Every service's messages linked in, so the pool knows them all.
  for (const auto* d : {v1::InferRequest::descriptor(), v1::PredictRequest::descriptor(),
                        v1::StreamFramesRequest::descriptor(), v1::ControllerSessionRequest::descriptor(),
                        v1::StartTrainingRequest::descriptor(), v1::StartLabelingRequest::descriptor()})
    ASSERT_NE(d, nullptr);
  const auto* pool = google::protobuf::DescriptorPool::generated_pool();
  ServerOptions server;
  for (const auto& [type, limit] : LargerRequestSizeLimits()) {
    EXPECT_NE(pool->FindMessageTypeByName(type), nullptr) << type << " is not a message of the API";
    EXPECT_LE(limit, static_cast<size_t>(server.max_message_bytes)) << type;
    EXPECT_GT(limit, kDefaultRequestSizeLimit) << type;
  }
  EXPECT_EQ(RequestSizeLimit("concepttree.v1.ListTasksRequest"), kDefaultRequestSizeLimit);
}

TEST(RequestLimits, TheStoreRefusesAnOversizedRequestOfASmallRpcOnly) {
  auto stack = testing::LocalStack::Start({"store"});
  ASSERT_TRUE(stack.ok()) << stack.status();
  auto store = v1::StoreService::NewStub(MakeChannel((*stack)->Address("store")));

  v1::GetEpisodeRequest get;
  get.set_episode_id(std::string(2 << 20, 'e'));
  v1::GetEpisodeResponse got;
  grpc::ClientContext c1;
  SetDeadline(&c1, 10000);
  const grpc::Status s = store->GetEpisode(&c1, get, &got);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED) << s.error_message();
  EXPECT_THAT(s.error_message(), HasSubstr("concepttree.v1.GetEpisodeRequest is 2097"));
  EXPECT_THAT(s.error_message(), HasSubstr("at most 1 MiB"));

  v1::PutFrameRequest put;
  put.mutable_frame()->set_episode_id("e");
  put.mutable_frame()->set_image(std::string(2 << 20, '\x7f'));
  v1::PutFrameResponse out;
  grpc::ClientContext c2;
  SetDeadline(&c2, 10000);
  const grpc::Status p = store->PutFrame(&c2, put, &out);
  EXPECT_NE(p.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED) << "a frame RPC takes 16 MiB: " << p.error_message();
  EXPECT_NE(p.error_code(), grpc::StatusCode::OK) << "2 MiB of 0x7f is not an image";

  v1::ListEpisodesRequest list;
  v1::ListEpisodesResponse episodes;
  grpc::ClientContext c3;
  SetDeadline(&c3, 10000);
  ASSERT_TRUE(store->ListEpisodes(&c3, list, &episodes).ok());
  EXPECT_EQ(episodes.episodes_size(), 0) << "nothing was stored";
}

}  // namespace
}  // namespace concepttree::services
