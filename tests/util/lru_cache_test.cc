#include "common/util/lru_cache.h"

#include <string>

#include "gtest/gtest.h"

namespace concepttree::util {
namespace {

TEST(LruCache, DropsTheLeastRecentlyUsedNotTheSmallestKey) {
  LruCache<std::string, int> cache(2);
  cache.Put("b", 1);
  cache.Put("a", 2);
  ASSERT_NE(cache.Find("b"), nullptr);  // "a" is now the least recently used
  cache.Put("c", 3);
  EXPECT_EQ(cache.size(), 2u);
  EXPECT_EQ(cache.Find("a"), nullptr);
  ASSERT_NE(cache.Find("b"), nullptr);
  EXPECT_EQ(*cache.Find("b"), 1);
  EXPECT_EQ(*cache.Find("c"), 3);
}

TEST(LruCache, PutReplacesAndRefreshes) {
  LruCache<std::string, int> cache(2);
  cache.Put("x", 1);
  cache.Put("y", 2);
  cache.Put("x", 10);  // "y" is now the least recently used
  cache.Put("z", 3);
  EXPECT_EQ(cache.Find("y"), nullptr);
  EXPECT_EQ(*cache.Find("x"), 10);
  EXPECT_EQ(cache.size(), 2u);
}

TEST(LruCache, CapacityZeroHoldsOne) {
  LruCache<int, int> cache(0);
  cache.Put(1, 1);
  cache.Put(2, 2);
  EXPECT_EQ(cache.size(), 1u);
  EXPECT_EQ(cache.Find(1), nullptr);
  EXPECT_EQ(*cache.Find(2), 2);
}

}  // namespace
}  // namespace concepttree::util
