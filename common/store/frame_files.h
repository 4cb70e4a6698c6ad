// Content-addressed frame image files beside the database (internal to the store).
//
//   <db>.frames/ab/ab12...ef.png      SHA-256 of the bytes, first two hex digits as folder
//
// A file is written to a temporary name and renamed into place, so a reader never sees a
// partial image; an existing file of the right size is reused (same bytes, same name).
// NewFileSet removes the files written by a transaction that did not commit.
//
//   NewFileSet created;
//   ASSIGN_OR_RETURN(bool fresh, WriteFrameFile(path, bytes));
//   if (fresh) created.Add(path);
//   ... insert rows, commit ...
//   created.Keep();          // otherwise its destructor deletes them
//
// Thread-safety: functions are safe on distinct paths; NewFileSet is not thread-safe.
#pragma once

#include <string>
#include <string_view>
#include <vector>

#include "absl/status/statusor.h"
#include "concepttree/v1/common.pb.h"

namespace concepttree::store {

// "png", "jpg" or "rgb".
std::string FrameFileExtension(v1::ImageEncoding encoding);
std::string FrameFilePath(const std::string& frames_dir, const std::string& sha256_hex, v1::ImageEncoding encoding);

// Writes `bytes` to `path` unless a file of that size is already there. Returns whether a
// new file was created. The file is fsync'ed before it is renamed into place and its directory
// (and the directory above, when the first was new) after, so a frame row committed after this
// never names a file a power loss took away.
absl::StatusOr<bool> WriteFrameFile(const std::string& path, std::string_view bytes);

class NewFileSet {
 public:
  NewFileSet() = default;
  ~NewFileSet();
  NewFileSet(const NewFileSet&) = delete;
  NewFileSet& operator=(const NewFileSet&) = delete;

  void Add(std::string path) { paths_.push_back(std::move(path)); }
  // The transaction committed: keep the files.
  void Keep() { paths_.clear(); }
  size_t size() const { return paths_.size(); }

 private:
  std::vector<std::string> paths_;
};

}  // namespace concepttree::store
