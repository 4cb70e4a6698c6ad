// The store service in process: a real gRPC server on 127.0.0.1:0 over a Store on a
// temporary file, called through the generated stub.
#include "services/store/store_service.h"

#include <filesystem>

#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "services/common/server.h"
#include "tests/store/sim_episode_util.h"
#include "tests/store/store_test_util.h"

namespace concepttree::services {
namespace {

using ::testing::ElementsAre;
using ::testing::HasSubstr;
using store::testing::FakePng;
using store::testing::SampleModel;
using store::testing::Step;
using store::testing::Ts;

class StoreServiceTest : public ::testing::Test {
 protected:
  void SetUp() override {
    store::StoreOptions so;
    so.database.path = dir_.file("store.db");
    auto s = store::Store::Open(so);
    ASSERT_TRUE(s.ok()) << s.status();
    store_ = *std::move(s);
    StoreServiceOptions svc;
    svc.import_root = dir_.file("imports");
    impl_ = std::make_unique<StoreServiceImpl>(store_.get(), svc);
    ServerOptions opt;
    opt.name = "store";
    opt.listen_address = "127.0.0.1:0";
    opt.log_requests = false;
    opt.health_names = {"concepttree.v1.StoreService"};
    auto host = ServiceHost::BuildAndStart(opt, {impl_.get()});
    ASSERT_TRUE(host.ok()) << host.status();
    host_ = *std::move(host);
    channel_ = MakeChannel(host_->address());
    stub_ = v1::StoreService::NewStub(channel_);
  }
  void TearDown() override {
    if (host_) host_->Shutdown();
  }

  std::unique_ptr<grpc::ClientContext> Ctx() {
    auto c = std::make_unique<grpc::ClientContext>();
    SetDeadline(c.get(), 10000);
    return c;
  }

  // The writes most scenarios need, each wrapped in its request message.
  grpc::Status CreateEpisode(const v1::Episode& e) {
    v1::CreateEpisodeRequest req;
    *req.mutable_episode() = e;
    v1::CreateEpisodeResponse out;
    return stub_->CreateEpisode(Ctx().get(), req, &out);
  }
  grpc::Status PutFrame(const v1::Frame& f, v1::Frame* stored) {
    v1::PutFrameRequest req;
    *req.mutable_frame() = f;
    v1::PutFrameResponse out;
    const grpc::Status s = stub_->PutFrame(Ctx().get(), req, &out);
    *stored = out.frame();
    return s;
  }
  grpc::Status PutDecision(const v1::Decision& d) {
    v1::PutDecisionRequest req;
    *req.mutable_decision() = d;
    v1::PutDecisionResponse out;
    return stub_->PutDecision(Ctx().get(), req, &out);
  }

  store::testing::TempDir dir_;
  std::unique_ptr<store::Store> store_;
  std::unique_ptr<StoreServiceImpl> impl_;
  std::unique_ptr<ServiceHost> host_;
  std::shared_ptr<grpc::Channel> channel_;
  std::unique_ptr<v1::StoreService::Stub> stub_;
};

// Long by design: one scenario in order, each step asserted where it happens.
TEST_F(StoreServiceTest, UnaryCallsRoundTripAndMapErrorCodes) {
  v1::PutConceptSetRequest pcs;
  pcs.mutable_concept_set()->set_task("fruits-snacks");
  pcs.mutable_concept_set()->add_concepts()->set_name("door_open");
  v1::PutConceptSetResponse put;
  ASSERT_TRUE(stub_->PutConceptSet(Ctx().get(), pcs, &put).ok());
  EXPECT_EQ(put.concept_set().version(), 1);

  v1::FreezeConceptSetRequest freeze;
  freeze.set_task("fruits-snacks");
  v1::FreezeConceptSetResponse frozen;
  ASSERT_TRUE(stub_->FreezeConceptSet(Ctx().get(), freeze, &frozen).ok());
  EXPECT_TRUE(frozen.concept_set().frozen());
  v1::GetConceptSetRequest get;
  get.set_task("fruits-snacks");
  v1::GetConceptSetResponse got;
  ASSERT_TRUE(stub_->GetConceptSet(Ctx().get(), get, &got).ok());
  EXPECT_EQ(got.concept_set().version(), 1);
  get.set_version(9);
  grpc::Status s = stub_->GetConceptSet(Ctx().get(), get, &got);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::NOT_FOUND);
  EXPECT_THAT(s.error_message(), HasSubstr("version 9 not found"));

  pcs.mutable_concept_set()->set_task("");
  s = stub_->PutConceptSet(Ctx().get(), pcs, &put);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_THAT(s.error_message(), HasSubstr("concept_set.task"));

  v1::ListTasksResponse tasks;
  ASSERT_TRUE(stub_->ListTasks(Ctx().get(), v1::ListTasksRequest(), &tasks).ok());
  EXPECT_THAT(tasks.tasks(), ElementsAre("fruits-snacks"));

  v1::Episode ep;
  ep.set_episode_id("ep-1");
  ep.set_task("fruits-snacks");
  ASSERT_TRUE(CreateEpisode(ep).ok());
  EXPECT_EQ(CreateEpisode(ep).error_code(), grpc::StatusCode::ALREADY_EXISTS);

  v1::Frame f;
  f.set_episode_id("ep-1");
  f.set_encoding(v1::IMAGE_ENCODING_PNG);
  f.set_image(FakePng("pixels"));
  v1::Frame stored;
  ASSERT_TRUE(PutFrame(f, &stored).ok());
  EXPECT_GT(stored.frame_id(), 0);
  v1::GetFrameRequest gf;
  gf.set_frame_id(stored.frame_id());
  v1::GetFrameResponse back;
  ASSERT_TRUE(stub_->GetFrame(Ctx().get(), gf, &back).ok());
  EXPECT_EQ(back.frame().image(), f.image());
  gf.set_frame_id(999);
  EXPECT_EQ(stub_->GetFrame(Ctx().get(), gf, &back).error_code(), grpc::StatusCode::NOT_FOUND);

  v1::PutModelRequest pm;
  *pm.mutable_model() = SampleModel();
  pm.set_activate(true);
  v1::PutModelResponse info;
  ASSERT_TRUE(stub_->PutModel(Ctx().get(), pm, &info).ok());
  EXPECT_EQ(info.model().model_version(), "fruits-snacks-1");
  EXPECT_TRUE(info.model().active());
  v1::GetModelRequest gm;
  gm.set_task("fruits-snacks");  // no version: the task's active model
  v1::GetModelResponse model;
  ASSERT_TRUE(stub_->GetModel(Ctx().get(), gm, &model).ok());
  EXPECT_EQ(model.model().model_version(), "fruits-snacks-1");
  gm.set_task("cola");
  EXPECT_EQ(stub_->GetModel(Ctx().get(), gm, &model).error_code(), grpc::StatusCode::NOT_FOUND);
  EXPECT_EQ(stub_->GetModel(Ctx().get(), v1::GetModelRequest(), &model).error_code(),
            grpc::StatusCode::INVALID_ARGUMENT);
  v1::PutModelRequest no_model;
  EXPECT_EQ(stub_->PutModel(Ctx().get(), no_model, &info).error_code(), grpc::StatusCode::INVALID_ARGUMENT);

  v1::GetDecisionRequest gd;
  gd.set_decision_id("nope");
  v1::GetDecisionResponse d;
  EXPECT_EQ(stub_->GetDecision(Ctx().get(), gd, &d).error_code(), grpc::StatusCode::NOT_FOUND);
  v1::PutInterventionRequest iv;
  iv.mutable_intervention()->set_decision_id("nope");
  iv.mutable_intervention()->add_edits()->set_concept_name("door_open");
  v1::PutInterventionResponse iv_out;
  s = stub_->PutIntervention(Ctx().get(), iv, &iv_out);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::FAILED_PRECONDITION);
  EXPECT_THAT(s.error_message(), HasSubstr("decision 'nope' does not exist"));

  v1::ImportEpisodeResponse ep_out;
  v1::ImportEpisodeRequest imp;
  imp.set_path("/etc");
  EXPECT_EQ(stub_->ImportEpisode(Ctx().get(), imp, &ep_out).error_code(), grpc::StatusCode::PERMISSION_DENIED);
  imp.set_path(dir_.file("imports/../store.db.frames"));  // escapes the root through ".."
  EXPECT_EQ(stub_->ImportEpisode(Ctx().get(), imp, &ep_out).error_code(), grpc::StatusCode::PERMISSION_DENIED);
  // One message for every refused path: whether it exists outside the root cannot be probed.
  auto refusal = [&](const std::string& path) {
    imp.set_path(path);
    const grpc::Status st = stub_->ImportEpisode(Ctx().get(), imp, &ep_out);
    EXPECT_EQ(st.error_code(), grpc::StatusCode::PERMISSION_DENIED) << path;
    std::string m = st.error_message();
    const size_t at = m.find(path);
    if (at != std::string::npos) m.replace(at, path.size(), "PATH");
    return m;
  };
  EXPECT_EQ(refusal("/etc"), refusal("/no/such/dir/anywhere"));
  // A symbolic link inside an episode directory (a frame leading out of it) is refused too.
  const std::string linked = dir_.file("imports/linked_episode");
  store::testing::WriteSmallEpisode(linked);
  std::filesystem::create_symlink("/etc/hostname", linked + "/frames/stolen.png");
  EXPECT_EQ(refusal(linked), refusal("/etc"));
  // ... and so is an episode directory that is itself a link to outside the root.
  std::filesystem::create_directory_symlink(dir_.file("."), dir_.file("imports/escape"));
  EXPECT_EQ(refusal(dir_.file("imports/escape")), refusal("/etc"));
}

TEST_F(StoreServiceTest, ImportEpisodeInsideTheImportRoot) {
  const std::string dir = dir_.file("imports/cola/train_000");
  store::testing::WriteSmallEpisode(dir);
  v1::PutConceptSetRequest set;
  *set.mutable_concept_set() = store::testing::TaskConceptSet("fruits-snacks");
  v1::PutConceptSetResponse set_out;
  ASSERT_TRUE(stub_->PutConceptSet(Ctx().get(), set, &set_out).ok());
  v1::PutSkillLibraryRequest lib;
  *lib.mutable_library() = store::testing::TaskSkillLibrary("fruits-snacks");
  v1::PutSkillLibraryResponse lib_out;
  ASSERT_TRUE(stub_->PutSkillLibrary(Ctx().get(), lib, &lib_out).ok());
  v1::ImportEpisodeRequest imp;
  imp.set_path(dir);
  imp.set_robot_id("panda-sim");
  v1::ImportEpisodeResponse imported;
  const grpc::Status s = stub_->ImportEpisode(Ctx().get(), imp, &imported);
  ASSERT_TRUE(s.ok()) << s.error_message();
  const v1::Episode& ep = imported.episode();
  EXPECT_EQ(ep.episode_id(), "fruits-snacks-train_000");
  EXPECT_EQ(ep.num_frames(), 2 * store::testing::kPerWindow);
  v1::ListLabelsRequest lr;
  lr.set_episode_id(ep.episode_id());
  lr.set_annotator("sim-vlm");
  v1::ListLabelsResponse labels;
  ASSERT_TRUE(stub_->ListLabels(Ctx().get(), lr, &labels).ok());
  EXPECT_GT(labels.labels_size(), 0);
  v1::ImportEpisodeResponse again;
  EXPECT_EQ(stub_->ImportEpisode(Ctx().get(), imp, &again).error_code(), grpc::StatusCode::ALREADY_EXISTS);
  imp.set_path(dir_.file("imports/missing"));
  EXPECT_EQ(stub_->ImportEpisode(Ctx().get(), imp, &again).error_code(), grpc::StatusCode::NOT_FOUND);
}

// Long by design: one scenario in order, each step asserted where it happens.
TEST_F(StoreServiceTest, AuditAndListFramesStream) {
  v1::PutModelRequest pm;
  *pm.mutable_model() = SampleModel();
  v1::PutModelResponse info;
  ASSERT_TRUE(stub_->PutModel(Ctx().get(), pm, &info).ok());
  v1::Episode ep;
  ep.set_episode_id("ep-1");
  ep.set_task("fruits-snacks");
  ASSERT_TRUE(CreateEpisode(ep).ok());
  for (int i = 0; i < 7; ++i) {
    v1::Frame f;
    f.set_episode_id("ep-1");
    f.set_sequence(i);
    f.set_step(0);
    f.set_window_index(i % 3);
    f.set_encoding(v1::IMAGE_ENCODING_PNG);
    f.set_image(FakePng(std::to_string(i)));
    v1::Frame out;
    ASSERT_TRUE(PutFrame(f, &out).ok());
  }
  for (int i = 0; i < 7; ++i) {
    v1::Decision d;
    d.set_decision_id("d" + std::to_string(i));
    d.set_model_version(info.model().model_version());
    d.set_episode_id("ep-1");
    d.set_skill(i % 2 ? "open(fridge)" : "close(fridge)");
    *d.mutable_path()->add_steps() = Step(0, i < 3 ? "door_open" : "mango_in_hand", 0.5, 0.7);
    *d.mutable_time() = Ts(1000 + i);
    ASSERT_TRUE(PutDecision(d).ok());
  }

  v1::AuditRequest q;
  q.set_page_size(2);
  q.set_concept_on_path("mango_in_hand");
  auto ctx = Ctx();
  auto reader = stub_->Audit(ctx.get(), q);
  v1::AuditResponse page;
  std::vector<std::string> ids;
  std::vector<int> sizes;
  bool last = false;
  while (reader->Read(&page)) {
    EXPECT_FALSE(last);
    last = page.last();
    sizes.push_back(page.decisions_size());
    for (const auto& d : page.decisions()) ids.push_back(d.decision_id());
  }
  ASSERT_TRUE(reader->Finish().ok());
  EXPECT_TRUE(last);
  EXPECT_THAT(ids, ElementsAre("d3", "d4", "d5", "d6"));
  EXPECT_THAT(sizes, ElementsAre(2, 2));

  q.set_intervened(static_cast<v1::InterventionFilter>(7));
  auto bad_ctx = Ctx();
  auto bad = stub_->Audit(bad_ctx.get(), q);
  while (bad->Read(&page)) {
  }
  grpc::Status s = bad->Finish();
  EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_THAT(s.error_message(), HasSubstr("audit.intervened"));

  v1::ListFramesRequest lf;
  lf.set_episode_id("ep-1");
  lf.set_decision_frames_only(true);
  lf.set_with_images(true);
  auto fctx = Ctx();
  auto frames = stub_->ListFrames(fctx.get(), lf);
  v1::ListFramesResponse item;
  std::vector<int64_t> seqs;
  while (frames->Read(&item)) {
    EXPECT_EQ(item.frame().image(), FakePng(std::to_string(item.frame().sequence())));
    seqs.push_back(item.frame().sequence());
  }
  ASSERT_TRUE(frames->Finish().ok());
  EXPECT_THAT(seqs, ElementsAre(0, 3, 6));

  lf.set_episode_id("nope");
  auto nctx = Ctx();
  auto none = stub_->ListFrames(nctx.get(), lf);
  while (none->Read(&item)) {
  }
  EXPECT_EQ(none->Finish().error_code(), grpc::StatusCode::NOT_FOUND);
}

// ListFrames, PutLabels, PutFeatures and GetFeatures go through the Store's library types
// (store_types.h): every request field reaches the Store and every result field comes back.
TEST_F(StoreServiceTest, LabelsAndFeaturesTranslateToTheLibraryTypes) {
  v1::Episode ep;
  ep.set_episode_id("ep-1");
  ep.set_task("fruits-snacks");
  ASSERT_TRUE(CreateEpisode(ep).ok());
  std::vector<int64_t> ids;
  for (int i = 0; i < 2; ++i) {
    v1::Frame f;
    f.set_episode_id("ep-1");
    f.set_sequence(i);
    f.set_encoding(v1::IMAGE_ENCODING_PNG);
    f.set_image(FakePng(std::to_string(i)));
    v1::Frame out;
    ASSERT_TRUE(PutFrame(f, &out).ok());
    ids.push_back(out.frame_id());
  }

  v1::PutLabelsRequest pl;
  for (int64_t id : ids) {
    v1::Label* l = pl.add_labels();
    l->set_frame_id(id);
    l->set_concept_name("door_open");
    l->set_value(1);
    l->set_annotator("human");
    l->set_raw_reply("yes");
  }
  v1::PutLabelsResponse plr;
  ASSERT_TRUE(stub_->PutLabels(Ctx().get(), pl, &plr).ok());
  EXPECT_EQ(plr.stored(), 2);
  auto labels = store_->ListLabels("ep-1", "human");
  ASSERT_TRUE(labels.ok()) << labels.status();
  ASSERT_EQ(labels->size(), 2u);
  EXPECT_EQ((*labels)[1].raw_reply(), "yes");
  pl.mutable_labels(1)->set_value(5);
  grpc::Status s = stub_->PutLabels(Ctx().get(), pl, &plr);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_THAT(s.error_message(), HasSubstr("labels[1].value"));

  v1::PutFeaturesRequest pf;
  pf.set_encoder_id("classic");
  pf.set_encoder_version("1");
  v1::FrameFeatures* ff = pf.add_features();
  ff->set_frame_id(ids[1]);
  for (float v : {0.25f, -2.0f}) ff->add_values(v);
  v1::PutFeaturesResponse pfr;
  ASSERT_TRUE(stub_->PutFeatures(Ctx().get(), pf, &pfr).ok());
  EXPECT_EQ(pfr.stored(), 1);
  v1::GetFeaturesRequest gf;
  gf.set_encoder_id("classic");
  gf.set_encoder_version("1");
  gf.add_frame_ids(ids[0]);
  gf.add_frame_ids(ids[1]);
  v1::GetFeaturesResponse got;
  ASSERT_TRUE(stub_->GetFeatures(Ctx().get(), gf, &got).ok());
  ASSERT_EQ(got.features_size(), 1);
  EXPECT_EQ(got.features(0).frame_id(), ids[1]);
  EXPECT_THAT(got.features(0).values(), ElementsAre(0.25f, -2.0f));
  EXPECT_THAT(got.missing_frame_ids(), ElementsAre(ids[0]));
  gf.set_encoder_version("");
  s = stub_->GetFeatures(Ctx().get(), gf, &got);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_THAT(s.error_message(), HasSubstr("get_features.encoder_version"));
  pf.set_encoder_id("");
  s = stub_->PutFeatures(Ctx().get(), pf, &pfr);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_THAT(s.error_message(), HasSubstr("put_features.encoder_id"));

  v1::ListFramesRequest lf;  // empty episode id: the library type's validation
  auto ctx = Ctx();
  auto frames = stub_->ListFrames(ctx.get(), lf);
  v1::ListFramesResponse f;
  while (frames->Read(&f)) {
  }
  s = frames->Finish();
  EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_THAT(s.error_message(), HasSubstr("list_frames.episode_id"));
}

}  // namespace
}  // namespace concepttree::services
