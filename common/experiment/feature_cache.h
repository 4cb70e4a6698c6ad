// Encoded features kept between experiment runs, keyed by the encoder's version and the
// content of the frame it encoded, so a rerun (another seed set, an ablation, the report
// regenerated) renders but does not re-encode what an earlier run already encoded.
//
//   ASSIGN_OR_RETURN(auto cache, FeatureCache::Open(dir, enc.version(), enc.dim()));
//   const uint64_t key = FeatureCache::KeyOf(image);       // FNV-1a of the pixels
//   if (!cache->Lookup(key, &values)) { ...encode...; cache->Insert(key, values); }
//   RETURN_IF_ERROR(cache->Flush());                       // appends the new entries
//
// One file per encoder version and dimension in `dir`: a header line
// "ctfc1 <dim> <version>\n", then records of a little-endian uint64 key and `dim` float32
// values. A truncated last record (a run killed while writing) is ignored; a file whose
// header does not match is left alone and a fresh file name is used. Appends take an
// exclusive flock, so two runs may share a cache directory.
//
// Thread-safety: Lookup and Insert may be called concurrently; Flush too.
#pragma once

#include <cstdint>
#include <memory>
#include <mutex>
#include <string>
#include <unordered_map>
#include <vector>

#include "absl/status/statusor.h"
#include <opencv2/core.hpp>

namespace concepttree::experiment {

class FeatureCache {
 public:
  static absl::StatusOr<std::unique_ptr<FeatureCache>> Open(const std::string& dir, const std::string& encoder_version,
                                                            int dim);

  // FNV-1a 64 over the image's size, type and pixel bytes.
  static uint64_t KeyOf(const cv::Mat& image);

  bool Lookup(uint64_t key, std::vector<float>* values);
  void Insert(uint64_t key, const std::vector<float>& values);
  absl::Status Flush();

  const std::string& path() const { return path_; }
  int64_t hits() const;
  int64_t misses() const;
  size_t size() const;

 private:
  FeatureCache() = default;

  std::string path_;
  std::string header_;
  int dim_ = 0;
  mutable std::mutex mu_;
  std::unordered_map<uint64_t, std::vector<float>> entries_;
  std::vector<uint64_t> pending_;  // inserted since the last Flush, in order
  int64_t hits_ = 0, misses_ = 0;
};

}  // namespace concepttree::experiment
