#include "common/output_file.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <filesystem>

namespace quadland {
namespace {

std::string Reason(int e) {
  std::string s = std::strerror(e);
  if (e == ENOSPC) s += " (ENOSPC)";
  if (e == EIO) s += " (EIO)";
  if (e == EFBIG) s += " (EFBIG)";
  if (e == EDQUOT) s += " (EDQUOT)";
  return s;
}

// Writes all of data; returns 0 or the errno of the failing write().
int WriteAll(int fd, const char* data, std::size_t n) {
  std::size_t done = 0;
  while (done < n) {
    const ssize_t w = ::write(fd, data + done, n - done);
    if (w < 0) {
      if (errno == EINTR) continue;
      return errno;
    }
    if (w == 0) return EIO;
    done += static_cast<std::size_t>(w);
  }
  return 0;
}

}  // namespace

OutputError::OutputError(const std::string& path, const std::string& what, int error_number)
    : std::runtime_error(path + ": " + what + ": " + Reason(error_number)), errno_(error_number) {}

void SyncParentDirectory(const std::string& path) {
  std::string dir = std::filesystem::path(path).parent_path().string();
  if (dir.empty()) dir = ".";
  const int fd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (fd < 0) throw OutputError(dir, "cannot open the directory to sync it", errno);
  if (::fsync(fd) != 0 && errno != EINVAL) {  // EINVAL: the file system cannot sync directories
    const int e = errno;
    ::close(fd);
    throw OutputError(dir, "cannot sync the directory", e);
  }
  ::close(fd);
}

void WriteFileAtomic(const std::string& path, const std::string& content) {
  const std::string tmp = path + ".tmp";
  const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) throw OutputError(tmp, "cannot create", errno);
  const auto fail = [&](const char* what, int e) {
    ::close(fd);
    ::unlink(tmp.c_str());
    return OutputError(path, what, e);
  };
  if (const int e = WriteAll(fd, content.data(), content.size())) throw fail("cannot write", e);
  if (::fsync(fd) != 0) throw fail("cannot write (fsync)", errno);
  if (::close(fd) != 0) {
    const int e = errno;
    ::unlink(tmp.c_str());
    throw OutputError(path, "cannot write (close)", e);
  }
  if (::rename(tmp.c_str(), path.c_str()) != 0) {
    const int e = errno;
    ::unlink(tmp.c_str());
    throw OutputError(path, "cannot rename the temporary file over it", e);
  }
  SyncParentDirectory(path);
}

void AppendRecord(int fd, const std::string& record, const std::string& path, bool sync) {
  struct stat st {};
  const bool sized = ::fstat(fd, &st) == 0;
  if (const int e = WriteAll(fd, record.data(), record.size())) {
    // Cut off what did get written, so the file ends on a whole record.
    if (sized) (void)!::ftruncate(fd, st.st_size);
    throw OutputError(path, "cannot append a record", e);
  }
  if (sync && ::fsync(fd) != 0) throw OutputError(path, "cannot write (fsync)", errno);
}

}  // namespace quadland
