#include "common/store/frame_files.h"

#include <fcntl.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <cstring>
#include <filesystem>

#include "absl/strings/str_cat.h"
#include "common/util/status_macros.h"

namespace concepttree::store {
namespace {

absl::Status ErrnoStatus(const std::string& what, const std::string& path, int err) {
  const std::string msg = absl::StrCat(what, " '", path, "': ", std::strerror(err));
  if (err == ENOSPC || err == EDQUOT) return absl::ResourceExhaustedError(msg);
  if (err == EACCES || err == EPERM || err == EROFS) return absl::FailedPreconditionError(msg);
  return absl::UnavailableError(msg);
}

// fsync of a directory, so the names renamed or created in it survive a power loss.
absl::Status SyncDirectory(const std::string& dir) {
  const int fd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (fd < 0) return ErrnoStatus("cannot open frame directory", dir, errno);
  const int rc = ::fsync(fd);
  const int err = errno;
  ::close(fd);
  if (rc != 0) return ErrnoStatus("cannot sync frame directory", dir, err);
  return absl::OkStatus();
}

}  // namespace

std::string FrameFileExtension(v1::ImageEncoding encoding) {
  switch (encoding) {
    case v1::IMAGE_ENCODING_PNG:
      return "png";
    case v1::IMAGE_ENCODING_JPEG:
      return "jpg";
    default:
      return "rgb";
  }
}

std::string FrameFilePath(const std::string& frames_dir, const std::string& sha, v1::ImageEncoding encoding) {
  return absl::StrCat(frames_dir, "/", sha.substr(0, 2), "/", sha, ".", FrameFileExtension(encoding));
}

absl::StatusOr<bool> WriteFrameFile(const std::string& path, std::string_view bytes) {
  std::error_code ec;
  const auto existing = std::filesystem::file_size(path, ec);
  if (!ec && existing == bytes.size()) return false;

  const std::filesystem::path parent = std::filesystem::path(path).parent_path();
  const bool new_directory = std::filesystem::create_directories(parent, ec);
  if (ec) return ErrnoStatus("cannot create frame directory", parent.string(), ec.value());

  static std::atomic<uint64_t> counter{0};
  const std::string tmp = absl::StrCat(path, ".tmp.", ::getpid(), ".", counter.fetch_add(1));
  const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) return ErrnoStatus("cannot create frame file", tmp, errno);
  size_t done = 0;
  while (done < bytes.size()) {
    const ssize_t n = ::write(fd, bytes.data() + done, bytes.size() - done);
    if (n < 0) {
      if (errno == EINTR) continue;
      const int err = errno;
      ::close(fd);
      ::unlink(tmp.c_str());
      return ErrnoStatus("cannot write frame file", tmp, err);
    }
    done += static_cast<size_t>(n);
  }
  if (::fsync(fd) != 0) {
    const int err = errno;
    ::close(fd);
    ::unlink(tmp.c_str());
    return ErrnoStatus("cannot sync frame file", tmp, err);
  }
  if (::close(fd) != 0) {
    const int err = errno;
    ::unlink(tmp.c_str());
    return ErrnoStatus("cannot close frame file", tmp, err);
  }
  if (::rename(tmp.c_str(), path.c_str()) != 0) {
    const int err = errno;
    ::unlink(tmp.c_str());
    return ErrnoStatus("cannot rename frame file into place", path, err);
  }
  RETURN_IF_ERROR(SyncDirectory(parent.string()));
  if (new_directory) RETURN_IF_ERROR(SyncDirectory(parent.parent_path().string()));
  return true;
}

NewFileSet::~NewFileSet() {
  for (const std::string& p : paths_) ::unlink(p.c_str());
}

}  // namespace concepttree::store
