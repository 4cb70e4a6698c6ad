#include "common/experiment/feature_cache.h"

#include <unistd.h>

#include <filesystem>
#include <fstream>

#include "gtest/gtest.h"

namespace concepttree::experiment {
namespace {

std::string TempDir() {
  const std::string d = "/tmp/ct_feature_cache_test_" + std::to_string(::getpid());
  std::filesystem::remove_all(d);
  return d;
}

TEST(FeatureCacheTest, KeepsEntriesAcrossOpensAndIgnoresATruncatedTail) {
  const std::string dir = TempDir();
  cv::Mat a(4, 4, CV_8UC3, cv::Scalar(1, 2, 3)), b = a.clone();
  b.at<cv::Vec3b>(2, 2)[1] = 9;
  EXPECT_NE(FeatureCache::KeyOf(a), FeatureCache::KeyOf(b));
  EXPECT_EQ(FeatureCache::KeyOf(a), FeatureCache::KeyOf(a.clone()));
  std::string path;
  {
    auto c = FeatureCache::Open(dir, "enc-v1", 3);
    ASSERT_TRUE(c.ok()) << c.status();
    std::vector<float> v;
    EXPECT_FALSE((*c)->Lookup(FeatureCache::KeyOf(a), &v));
    (*c)->Insert(FeatureCache::KeyOf(a), {1.f, 2.f, 3.f});
    (*c)->Insert(FeatureCache::KeyOf(b), {4.f, 5.f, 6.f});
    (*c)->Insert(7, {1.f});  // wrong width: ignored
    ASSERT_TRUE((*c)->Flush().ok());
    path = (*c)->path();
  }
  {
    auto c = FeatureCache::Open(dir, "enc-v1", 3);
    ASSERT_TRUE(c.ok());
    std::vector<float> v;
    ASSERT_TRUE((*c)->Lookup(FeatureCache::KeyOf(b), &v));
    EXPECT_EQ(v, (std::vector<float>{4.f, 5.f, 6.f}));
    EXPECT_EQ((*c)->size(), 2u);
    EXPECT_EQ((*c)->hits(), 1);
  }
  // Another encoder version does not see them.
  auto other = FeatureCache::Open(dir, "enc-v2", 3);
  ASSERT_TRUE(other.ok());
  EXPECT_EQ((*other)->size(), 0u);
  // A run killed mid-write leaves a partial record: the whole ones still load.
  std::filesystem::resize_file(path, std::filesystem::file_size(path) - 5);
  auto c = FeatureCache::Open(dir, "enc-v1", 3);
  ASSERT_TRUE(c.ok());
  EXPECT_EQ((*c)->size(), 1u);
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace concepttree::experiment
