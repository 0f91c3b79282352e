#include "common/output_file.h"

#include <fcntl.h>
#include <gtest/gtest.h>
#include <sys/mount.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "tests/common/file_size_limit.h"

namespace quadland {
namespace {

namespace fs = std::filesystem;

std::string TempDir(const std::string& name) {
  const fs::path p =
      fs::path(::testing::TempDir()) / ("ql_output_" + std::to_string(::getpid()) + "_" + name);
  fs::remove_all(p);
  fs::create_directories(p);
  return p.string();
}

std::string Read(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

TEST(WriteFileAtomic, ReplacesTheWholeFileAndLeavesNoTemporary) {
  const std::string dir = TempDir("replace");
  const std::string path = dir + "/summary.json";
  WriteFileAtomic(path, "old\n");
  WriteFileAtomic(path, "new content\n");
  EXPECT_EQ(Read(path), "new content\n");
  EXPECT_FALSE(fs::exists(path + ".tmp"));
  EXPECT_THROW(WriteFileAtomic(dir + "/no/such/dir/f", "x"), OutputError);
}

TEST(WriteFileAtomic, AFailedWriteKeepsThePreviousFile) {
  const std::string dir = TempDir("efbig");
  const std::string path = dir + "/summary.json";
  WriteFileAtomic(path, "previous\n");
  const int rc = testing::InChildWithFileLimit(1000, [&]() -> int {
    try {
      WriteFileAtomic(path, std::string(5000, 'x'));
      return 1;
    } catch (const OutputError& e) {
      const std::string what = e.what();
      return e.error_number() == EFBIG && what.find(path) != std::string::npos &&
                     what.find("EFBIG") != std::string::npos
                 ? 0
                 : 2;
    }
  });
  EXPECT_EQ(rc, 0);
  EXPECT_EQ(Read(path), "previous\n");
  EXPECT_FALSE(fs::exists(path + ".tmp"));
}

TEST(AppendRecord, AHalfWrittenRecordIsCutOff) {
  const std::string dir = TempDir("append");
  const std::string path = dir + "/trials.jsonl";
  const int rc = testing::InChildWithFileLimit(250, [&]() -> int {
    const int fd = ::open(path.c_str(), O_WRONLY | O_APPEND | O_CREAT, 0644);
    int written = 0;
    try {
      for (; written < 100; ++written) AppendRecord(fd, std::string(59, 'r') + "\n", path, true);
    } catch (const OutputError& e) {
      return written == 4 && e.error_number() == EFBIG ? 0 : 2;  // 4 x 60 bytes fit in 250
    }
    return 1;
  });
  EXPECT_EQ(rc, 0);
  EXPECT_EQ(Read(path).size(), 240u);  // four whole records, not the 10 bytes of the fifth
}

TEST(AppendRecord, FullDeviceIsEnospc) {
  const int fd = ::open("/dev/full", O_WRONLY | O_APPEND);
  ASSERT_GE(fd, 0);
  try {
    AppendRecord(fd, "{}\n", "/dev/full", false);
    ADD_FAILURE() << "no error on /dev/full";
  } catch (const OutputError& e) {
    EXPECT_EQ(e.error_number(), ENOSPC);
    EXPECT_NE(std::string(e.what()).find("No space left on device"), std::string::npos);
  }
  ::close(fd);
}

// A real full file system (a 16 KiB tmpfs); needs CAP_SYS_ADMIN, skipped without it.
TEST(WriteFileAtomic, FullTmpfsIsEnospcAndKeepsThePreviousFile) {
  const std::string dir = TempDir("tmpfs");
  if (::mount("tmpfs", dir.c_str(), "tmpfs", 0, "size=16k") != 0) {
    GTEST_SKIP() << "cannot mount a tmpfs here: " << std::strerror(errno);
  }
  const std::string path = dir + "/summary.json";
  WriteFileAtomic(path, "previous\n");
  try {
    WriteFileAtomic(path, std::string(64 << 10, 'x'));
    ADD_FAILURE() << "64 KiB written to a 16 KiB tmpfs";
  } catch (const OutputError& e) {
    EXPECT_EQ(e.error_number(), ENOSPC) << e.what();
  }
  EXPECT_EQ(Read(path), "previous\n");
  EXPECT_FALSE(fs::exists(path + ".tmp"));
  ::umount(dir.c_str());
}

}  // namespace
}  // namespace quadland
