// `quadland sweep` and `quadland land` when --out fills up (a small tmpfs: ENOSPC; ulimit -f:
// EFBIG): exit 1 with a message naming the file and the reason, every trial already recorded
// kept whole, summary.json never half written; a rerun with room resumes.
#include <gtest/gtest.h>
#include <sys/mount.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>
#include <string>

namespace {

namespace fs = std::filesystem;

std::string TempPath(const std::string& name) {
  return ::testing::TempDir() + "ql_outfull_" + std::to_string(::getpid()) + "_" + name;
}

std::string ReadText(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

struct Result {
  int status = -1;
  std::string err;
};

Result RunQuadland(const std::string& prefix, const std::string& args) {
  const std::string err = TempPath("stderr.txt");
  const std::string cmd = prefix + std::string(QL_QUADLAND) + " " + args + " >/dev/null 2>" + err;
  const int rc = std::system(cmd.c_str());
  return {WIFEXITED(rc) ? WEXITSTATUS(rc) : -1, ReadText(err)};
}

// The default landing scene cut to 0.3 s (a trial ends in timeout at once), assets absolute.
std::string ShortScene() {
  std::string text = ReadText(std::string(QL_SOURCE_DIR) + "/scenes/landing.yaml");
  for (std::size_t p; (p = text.find("../assets/")) != std::string::npos;) {
    text.replace(p, 10, std::string(QL_SOURCE_DIR) + "/assets/");
  }
  const std::size_t d = text.find("\nduration:");
  text.replace(d, text.find('\n', d + 1) - d, "\nduration: 0.3");
  const std::string path = TempPath("short.yaml");
  std::ofstream(path) << text;
  return path;
}

// Every line of DIR/trials.jsonl is a whole record; returns the indices.
std::set<int> Indices(const std::string& dir) {
  const std::string text = ReadText(dir + "/trials.jsonl");
  EXPECT_TRUE(text.empty() || text.back() == '\n') << "torn last line";
  std::istringstream in(text);
  std::set<int> out;
  for (std::string line; std::getline(in, line);) {
    EXPECT_TRUE(out.insert(nlohmann::json::parse(line)["index"].get<int>()).second);
  }
  return out;
}

class Tmpfs {
 public:
  explicit Tmpfs(const std::string& size) : dir_(TempPath("mnt_" + size)) {
    fs::create_directories(dir_);
    ok_ = ::mount("tmpfs", dir_.c_str(), "tmpfs", 0, ("size=" + size).c_str()) == 0;
    if (!ok_) error_ = std::strerror(errno);
  }
  ~Tmpfs() {
    if (ok_) ::umount2(dir_.c_str(), MNT_DETACH);
  }
  bool ok() const { return ok_; }
  const std::string& error() const { return error_; }
  const std::string& dir() const { return dir_; }

 private:
  std::string dir_;
  bool ok_ = false;
  std::string error_;
};

void ExpectStoppedThenResumed(const std::string& scene, const std::string& full_dir,
                              const Result& r, const std::string& reason) {
  EXPECT_EQ(r.status, 1) << r.err;
  EXPECT_NE(r.err.find("trials.jsonl"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find(reason), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("rerun the same command to resume"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(full_dir + "/summary.json"));
  const std::set<int> kept = Indices(full_dir);
  EXPECT_GT(kept.size(), 0u);
  EXPECT_LT(kept.size(), 24u);
  // Resume where there is room: the kept trials are not run again, the rest are.
  const std::string roomy = TempPath("roomy");
  fs::remove_all(roomy);
  fs::copy(full_dir, roomy, fs::copy_options::recursive);
  const Result again = RunQuadland("", "sweep " + scene + " --trials 24 --jobs 2 --out " + roomy);
  ASSERT_EQ(again.status, 0) << again.err;
  EXPECT_NE(again.err.find(std::to_string(kept.size()) + " already recorded"), std::string::npos)
      << again.err;
  EXPECT_EQ(Indices(roomy).size(), 24u);
  const auto s = nlohmann::json::parse(ReadText(roomy + "/summary.json"));
  EXPECT_EQ(s["trials"], 24);
  EXPECT_TRUE(s["complete"].get<bool>());
}

TEST(OutputFull, SweepOnAFullTmpfsExits1AndKeepsTheRecordedTrials) {
  Tmpfs t("8k");
  if (!t.ok()) GTEST_SKIP() << "cannot mount a tmpfs here: " << t.error();
  const std::string scene = ShortScene();
  const std::string out = t.dir() + "/sweep";
  const Result r = RunQuadland("", "sweep " + scene + " --trials 24 --jobs 2 --out " + out);
  ExpectStoppedThenResumed(scene, out, r, "No space left on device");
}

TEST(OutputFull, SweepOverUlimitFExits1AndKeepsTheRecordedTrials) {
  const std::string scene = ShortScene();
  const std::string out = TempPath("ulimit");
  fs::remove_all(out);
  const Result r =
      RunQuadland("prlimit --fsize=3000 ", "sweep " + scene + " --trials 24 --jobs 2 --out " + out);
  ExpectStoppedThenResumed(scene, out, r, "EFBIG");
}

TEST(OutputFull, LandOnAFullTmpfsExits1WithoutAHalfSummary) {
  Tmpfs t("8k");
  if (!t.ok()) GTEST_SKIP() << "cannot mount a tmpfs here: " << t.error();
  const std::string scene = ShortScene();
  const std::string out = t.dir() + "/land";
  {  // Fill the file system: the run's first write fails.
    std::ofstream filler(t.dir() + "/filler", std::ios::binary);
    const std::string block(1024, 'f');
    for (int i = 0; i < 64 && filler; ++i) filler.write(block.data(), block.size());
  }
  const Result r = RunQuadland("", "land " + scene + " --out " + out);
  EXPECT_EQ(r.status, 1) << r.err;
  EXPECT_NE(r.err.find("No space left on device"), std::string::npos) << r.err;
  // Either no summary.json or a whole one, never a part.
  if (fs::exists(out + "/summary.json")) {
    EXPECT_TRUE(nlohmann::json::accept(ReadText(out + "/summary.json")));
  }
  EXPECT_FALSE(fs::exists(out + "/summary.json.tmp"));
}

}  // namespace
