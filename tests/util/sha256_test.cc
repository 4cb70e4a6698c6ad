#include "common/util/sha256.h"

#include <fstream>
#include <string>

#include "gtest/gtest.h"

namespace concepttree::util {
namespace {

// FIPS 180-2 appendix B vectors and the empty message.
TEST(Sha256, KnownVectors) {
  EXPECT_EQ(Sha256Hex(""), "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855");
  EXPECT_EQ(Sha256Hex("abc"), "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
  EXPECT_EQ(Sha256Hex("abcdbcdecdefdefgefghfghighijhijkijkljklmklmnlmnomnopnopq"),
            "248d6a61d20638b8e5c026930c3e6039a33ce45964ff2167f6ecedd419db06c1");
  EXPECT_EQ(Sha256Hex(std::string(1000000, 'a')),
            "cdc76e5c9914fb9281a1c7e284d73e67f1809a48a497200e046d39ccc7112cd0");
}

TEST(Sha256, IncrementalUpdatesMatchOneShotAtEveryBlockBoundary) {
  std::string msg;
  for (int i = 0; i < 300; ++i) msg.push_back(static_cast<char>((i * 131 + 7) & 0xff));
  for (size_t len : {0u, 1u, 55u, 56u, 57u, 63u, 64u, 65u, 119u, 120u, 128u, 300u}) {
    const std::string m = msg.substr(0, len);
    for (size_t chunk : {1u, 3u, 64u, 100u}) {
      Sha256 h;
      for (size_t i = 0; i < m.size(); i += chunk) h.Update(std::string_view(m).substr(i, chunk));
      EXPECT_EQ(Sha256::ToHex(h.Finish()), Sha256Hex(m)) << "len " << len << " chunk " << chunk;
    }
  }
}

TEST(Sha256, OfAFileIsOfItsBytesAndAMissingFileIsNotFound) {
  const std::string path = ::testing::TempDir() + "/sha256_of_file.bin";
  const std::string bytes = std::string(3 << 20, 'x') + "tail";  // more than one 1 MiB block
  std::ofstream(path, std::ios::binary) << bytes;
  const absl::StatusOr<std::string> got = Sha256OfFile(path);
  ASSERT_TRUE(got.ok()) << got.status();
  EXPECT_EQ(*got, Sha256Hex(bytes));
  const absl::StatusOr<std::string> missing = Sha256OfFile(path + ".missing");
  EXPECT_EQ(missing.status().code(), absl::StatusCode::kNotFound);
  EXPECT_NE(missing.status().message().find(path + ".missing"), std::string::npos);
}

}  // namespace
}  // namespace concepttree::util
