#include "common/util/hash.h"
#include "common/experiment/feature_cache.h"

#include <sys/file.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"

namespace concepttree::experiment {
namespace {


}  // namespace

uint64_t FeatureCache::KeyOf(const cv::Mat& image) {
  const int meta[3] = {image.rows, image.cols, image.type()};
  uint64_t h = util::Fnv1a64(meta, sizeof meta);
  for (int y = 0; y < image.rows; ++y) h = util::Fnv1a64(image.ptr(y), image.cols * image.elemSize(), h);
  return h;
}

absl::StatusOr<std::unique_ptr<FeatureCache>> FeatureCache::Open(const std::string& dir,
                                                                 const std::string& encoder_version, int dim) {
  if (dim <= 0) return absl::InvalidArgumentError(absl::StrCat("feature cache: dimension must be positive, got ", dim));
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec) return absl::UnavailableError(absl::StrCat("feature cache: cannot create '", dir, "': ", ec.message()));
  auto cache = std::unique_ptr<FeatureCache>(new FeatureCache());
  cache->dim_ = dim;
  cache->header_ = absl::StrCat("ctfc1 ", dim, " ", encoder_version, "\n");
  const uint64_t id = util::Fnv1a64(encoder_version.data(), encoder_version.size());
  for (int attempt = 0;; ++attempt) {
    cache->path_ = absl::StrFormat("%s/%016x-%d%s.ctfc", dir, id, dim, attempt ? absl::StrCat("-", attempt) : "");
    std::ifstream in(cache->path_, std::ios::binary);
    if (!in) break;  // a new file
    std::string header;
    std::getline(in, header);
    if (header + "\n" != cache->header_) {
      if (attempt < 8) continue;  // another version hashed to the same name: use the next name
      return absl::FailedPreconditionError(absl::StrCat("feature cache: '", cache->path_, "' has another header"));
    }
    std::vector<float> v(dim);
    uint64_t key = 0;
    while (in.read(reinterpret_cast<char*>(&key), sizeof key) &&
           in.read(reinterpret_cast<char*>(v.data()), static_cast<std::streamsize>(sizeof(float) * dim)))
      cache->entries_[key] = v;
    break;
  }
  return cache;
}

bool FeatureCache::Lookup(uint64_t key, std::vector<float>* values) {
  std::lock_guard<std::mutex> lock(mu_);
  auto it = entries_.find(key);
  if (it == entries_.end()) {
    ++misses_;
    return false;
  }
  ++hits_;
  *values = it->second;
  return true;
}

void FeatureCache::Insert(uint64_t key, const std::vector<float>& values) {
  if (static_cast<int>(values.size()) != dim_) return;
  std::lock_guard<std::mutex> lock(mu_);
  if (entries_.emplace(key, values).second) pending_.push_back(key);
}

absl::Status FeatureCache::Flush() {
  std::lock_guard<std::mutex> lock(mu_);
  if (pending_.empty()) return absl::OkStatus();
  FILE* f = std::fopen(path_.c_str(), "ab");
  if (f == nullptr)
    return absl::UnavailableError(absl::StrCat("feature cache: cannot append to '", path_, "': ", std::strerror(errno)));
  flock(fileno(f), LOCK_EX);
  std::fseek(f, 0, SEEK_END);
  bool ok = true;
  if (std::ftell(f) == 0) ok = std::fwrite(header_.data(), 1, header_.size(), f) == header_.size();
  for (uint64_t key : pending_) {
    const std::vector<float>& v = entries_.at(key);
    ok = ok && std::fwrite(&key, sizeof key, 1, f) == 1 &&
         std::fwrite(v.data(), sizeof(float), v.size(), f) == v.size();
  }
  ok = std::fflush(f) == 0 && ok;
  flock(fileno(f), LOCK_UN);
  ok = std::fclose(f) == 0 && ok;
  if (!ok) return absl::UnavailableError(absl::StrCat("feature cache: writing '", path_, "' failed"));
  pending_.clear();
  return absl::OkStatus();
}

int64_t FeatureCache::hits() const {
  std::lock_guard<std::mutex> lock(mu_);
  return hits_;
}
int64_t FeatureCache::misses() const {
  std::lock_guard<std::mutex> lock(mu_);
  return misses_;
}
size_t FeatureCache::size() const {
  std::lock_guard<std::mutex> lock(mu_);
  return entries_.size();
}

}  // namespace concepttree::experiment
