// `quadland estimate` with bad input (issue 4 must-show g): unreadable, corrupt, empty and
// wrong-size images and an image without markers each give one clear JSON line, never a crash;
// exit status 2 when an image could not be used, 0 when all were read; bad board/camera exit 2.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

namespace {

const std::string kBoard = std::string(QL_SOURCE_DIR) + "/assets/boards/default.board";
const std::string kCamera = std::string(QL_SOURCE_DIR) + "/assets/cameras/quickcam_messenger.yaml";

std::string TempPath(const std::string& name) {
  return ::testing::TempDir() + "ql_est_" + std::to_string(::getpid()) + "_" + name;
}

struct Result {
  int status = -1;
  std::vector<nlohmann::json> lines;
  std::string err;
};

Result Invoke(const std::string& args) {
  const std::string out = TempPath("stdout.txt"), err = TempPath("stderr.txt");
  const std::string cmd = std::string(QL_QUADLAND) + " estimate " + args + " >" + out + " 2>" + err;
  const int rc = std::system(cmd.c_str());
  Result r;
  r.status = WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
  std::ifstream in(out);
  std::string line;
  while (std::getline(in, line)) r.lines.push_back(nlohmann::json::parse(line));
  std::ifstream e(err);
  std::stringstream ss;
  ss << e.rdbuf();
  r.err = ss.str();
  return r;
}

// A binary PGM (P5) of w x h pixels of grey g; `truncate` drops the last bytes.
std::string WritePgm(const std::string& name, int w, int h, unsigned char g, int truncate = 0) {
  const std::string path = TempPath(name);
  std::ofstream f(path, std::ios::binary);
  f << "P5\n" << w << " " << h << "\n255\n";
  std::string px(static_cast<std::size_t>(w) * h - truncate, static_cast<char>(g));
  f << px;
  return path;
}

TEST(Estimate, BadImagesGiveOneErrorLineEachAndExit2) {
  const std::string missing = TempPath("missing.png");
  const std::string empty = TempPath("empty.png");
  { std::ofstream(empty, std::ios::binary); }
  const std::string corrupt = TempPath("corrupt.png");
  {
    std::ofstream f(corrupt, std::ios::binary);
    f << "\x89PNG\r\n\x1a\n" << std::string(200, '\x5a');
  }
  const std::string small = WritePgm("small.pgm", 100, 80, 128);
  const std::string blank = WritePgm("blank.pgm", 640, 480, 200);
  const Result r = Invoke("--board " + kBoard + " --camera " + kCamera + " " + missing + " " + empty +
                       " " + corrupt + " " + small + " " + blank);
  EXPECT_EQ(r.status, 2) << r.err;
  ASSERT_EQ(r.lines.size(), 5u) << r.err;
  for (int i = 0; i < 4; ++i) {
    EXPECT_FALSE(r.lines[i]["ok"].get<bool>()) << r.lines[i].dump();
    EXPECT_FALSE(r.lines[i]["error"].get<std::string>().empty());
  }
  EXPECT_EQ(r.lines[0]["image"], missing);
  EXPECT_NE(r.lines[1]["error"].get<std::string>().find("empty"), std::string::npos);
  EXPECT_NE(r.lines[3]["error"].get<std::string>().find("100x80"), std::string::npos);
  // No markers: read fine, nothing detected, not an error.
  EXPECT_TRUE(r.lines[4]["ok"].get<bool>());
  EXPECT_FALSE(r.lines[4]["detected"].get<bool>());
  EXPECT_TRUE(r.lines[4]["ids"].empty());
}

TEST(Estimate, ImageWithoutMarkersExits0) {
  const std::string blank = WritePgm("blank0.pgm", 640, 480, 30);
  const std::string truncated = WritePgm("trunc.pgm", 640, 480, 30, 1000);
  Result r = Invoke("--board " + kBoard + " --camera " + kCamera + " " + blank);
  EXPECT_EQ(r.status, 0) << r.err;
  ASSERT_EQ(r.lines.size(), 1u);
  EXPECT_FALSE(r.lines[0]["detected"].get<bool>());
  // A truncated file either decodes (OpenCV pads) or is reported; never a crash.
  r = Invoke("--board " + kBoard + " --camera " + kCamera + " " + truncated);
  EXPECT_TRUE(r.status == 0 || r.status == 2) << r.err;
  ASSERT_EQ(r.lines.size(), 1u);
}

TEST(Estimate, BadBoardCameraOrImuExit2) {
  const std::string blank = WritePgm("blank1.pgm", 640, 480, 30);
  Result r = Invoke("--board /nonexistent.board --camera " + kCamera + " " + blank);
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find("/nonexistent.board"), std::string::npos) << r.err;
  r = Invoke("--board " + kBoard + " --camera " + kBoard + " " + blank);
  EXPECT_EQ(r.status, 2);
  r = Invoke("--board " + kBoard + " --camera " + kCamera + " --imu 0.1 " + blank);
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find("--imu"), std::string::npos) << r.err;
}

}  // namespace
