// Output files that survive a crash, a full disk or an I/O error.
//
// WriteFileAtomic: readers (and a later run) see either the old content or the whole new one,
// never a part: the text goes to a temporary file beside the target, is fsync()ed, renamed over
// the target, and the directory is fsync()ed so the rename itself is durable.
// AppendRecord: appends one record to an open file; if the write fails half way (ENOSPC, EFBIG,
// EIO) the file is cut back to its former length, so it never ends in a torn record that this
// process wrote.
// Both throw OutputError naming the file and the system's reason; nothing is left behind
// (no temporary file). The command lines exit 1 on it (a failed run, not bad input).
#pragma once

#include <stdexcept>
#include <string>

namespace quadland {

class OutputError : public std::runtime_error {
 public:
  OutputError(const std::string& path, const std::string& what, int error_number);
  int error_number() const { return errno_; }  // errno of the failed call

 private:
  int errno_;
};

void WriteFileAtomic(const std::string& path, const std::string& content);

// fd open for writing with O_APPEND; `path` is for messages. With sync, fsync()s after the
// write (a failed fsync throws too).
void AppendRecord(int fd, const std::string& record, const std::string& path, bool sync);

// fsync() of the directory holding `path` (makes a create or rename in it durable).
void SyncParentDirectory(const std::string& path);

}  // namespace quadland
