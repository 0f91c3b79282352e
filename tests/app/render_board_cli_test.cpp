// quadland render / board from the command line (issue 3): outputs, sidecar, bad input -> exit 2
// with file and line.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>

namespace {

struct Result {
  int code;
  std::string err;
};

Result Quadland(const std::string& args) {
  const std::string errfile =
      (std::filesystem::temp_directory_path() / ("ql_c_err_" + std::to_string(getpid()))).string();
  const std::string cmd =
      "LP_NUM_THREADS=1 " + std::string(QL_QUADLAND) + " " + args + " 2>" + errfile + " >/dev/null";
  const int status = std::system(cmd.c_str());
  std::ifstream in(errfile);
  std::string err((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  std::filesystem::remove(errfile);
  return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, err};
}

const std::string kSrc = QL_SOURCE_DIR;
const std::string kBad = kSrc + "/tests/estimator/bad_input/";

std::filesystem::path TempDir() {
  auto d = std::filesystem::temp_directory_path() / ("ql_c_" + std::to_string(getpid()));
  std::filesystem::create_directories(d);
  return d;
}

// A copy of the landing scene whose camera or board is replaced by a (bad) file.
std::string SceneWith(const std::string& key, const std::string& file) {
  const auto dir = TempDir();
  std::ifstream in(kSrc + "/scenes/landing.yaml");
  std::ofstream out(dir / ("scene_" + key + ".yaml"));
  std::string line;
  while (std::getline(in, line)) {
    auto pos = line.find("../assets");
    if (pos != std::string::npos) line.replace(pos, 9, kSrc + "/assets");
    if (line.rfind(key + ":", 0) == 0) line = key + ": " + file;
    out << line << "\n";
  }
  return (dir / ("scene_" + key + ".yaml")).string();
}

TEST(RenderCli, WritesImageAndSidecar) {
  const auto out = (TempDir() / "r.png").string();
  const Result r = Quadland("render " + kSrc +
                            "/scenes/landing.yaml --pose 0.05,0.03,1.05,0,0,0.3 --out " + out);
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_TRUE(std::filesystem::exists(out));
  std::ifstream in(out + ".json");
  const nlohmann::json j = nlohmann::json::parse(in);
  EXPECT_NEAR(j["camera"]["p_G_C"][2].get<double>(), 1.0, 1e-9);  // 5 cm mount below the CM
  ASSERT_EQ(j["markers"].size(), 4u);
  int in_frame = 0;
  for (const auto& m : j["markers"])
    for (const auto& c : m["corners"]) in_frame += c["in_frame"].get<bool>();
  EXPECT_EQ(in_frame, 16);  // the whole board is in view from 1 m
  EXPECT_TRUE(j["reference_point"]["in_frame"].get<bool>());
}

TEST(RenderCli, BadAssetsExitTwoWithFileAndLine) {
  struct Case {
    const char* key;
    const char* file;
    const char* where;  // "file:line"
  };
  for (const Case& c :
       {Case{"board", "board_duplicate.board", "board_duplicate.board:4"},
        Case{"board", "board_overlap.board", "board_overlap.board:3"},
        Case{"board", "board_garbage.board", "board_garbage.board:1"},
        Case{"camera", "camera_focal_zero.yaml", "camera_focal_zero.yaml:4"},
        Case{"camera", "camera_wrong_dims.yaml", "camera_wrong_dims.yaml:4"},
        Case{"camera", "camera_missing_matrix.yaml", "camera_missing_matrix.yaml:1"}}) {
    const std::string scene = SceneWith(c.key, kBad + c.file);
    const Result r = Quadland("render " + scene + " --pose 0,0,1,0,0,0 --out " +
                              (TempDir() / "bad.png").string());
    EXPECT_EQ(r.code, 2) << c.file << ": " << r.err;
    EXPECT_NE(r.err.find(c.where), std::string::npos) << r.err;
  }
}

TEST(BoardCli, PrintableA4At300DpiWithPhys) {
  const auto out = (TempDir() / "board.png").string();
  const Result r = Quadland("board --out " + out);
  ASSERT_EQ(r.code, 0) << r.err;
  std::ifstream in(out, std::ios::binary);
  std::string png((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  ASSERT_GT(png.size(), 64u);
  auto be32 = [&](std::size_t at) {
    return (static_cast<unsigned>(static_cast<unsigned char>(png[at])) << 24) |
           (static_cast<unsigned>(static_cast<unsigned char>(png[at + 1])) << 16) |
           (static_cast<unsigned>(static_cast<unsigned char>(png[at + 2])) << 8) |
           static_cast<unsigned>(static_cast<unsigned char>(png[at + 3]));
  };
  EXPECT_EQ(be32(16), 2480u);  // A4 width at 300 dpi
  EXPECT_EQ(be32(20), 3508u);  // A4 height
  const auto phys = png.find("pHYs");
  ASSERT_NE(phys, std::string::npos);
  EXPECT_EQ(be32(phys + 4), 11811u);  // pixels per metre = 300 dpi
  EXPECT_EQ(png[phys + 12], 1);       // unit: metre
  const Result bad = Quadland("board --board " + kBad + "board_id_range.board --out " + out);
  EXPECT_EQ(bad.code, 2);
  EXPECT_NE(bad.err.find("board_id_range.board:3"), std::string::npos) << bad.err;
}

}  // namespace
