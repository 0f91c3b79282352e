// quadland config: the key reference in docs/config-keys.md is the one the tables generate, and
// a scene resolved for one trial reruns that trial exactly.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <array>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

namespace {

const std::string kSrc = QL_SOURCE_DIR;

std::string RunQuadland(const std::string& args, int* status) {
  std::string out;
  FILE* p = popen((std::string(QL_QUADLAND) + " " + args + " 2>&1").c_str(), "r");
  std::array<char, 4096> buf;
  std::size_t n;
  while ((n = fread(buf.data(), 1, buf.size(), p)) > 0) out.append(buf.data(), n);
  *status = WEXITSTATUS(pclose(p));
  return out;
}

TEST(ConfigCli, KeyReferenceIsCurrent) {
  int status = -1;
  const std::string generated = RunQuadland("config --keys", &status);
  ASSERT_EQ(status, 0) << generated;
  std::ifstream in(kSrc + "/docs/config-keys.md");
  std::stringstream file;
  file << in.rdbuf();
  EXPECT_EQ(file.str(), generated)
      << "docs/config-keys.md is stale: build/quadland config --keys > docs/config-keys.md";
  EXPECT_NE(generated.find("| `controller.landing.z_step` | m | (0, 0.5] | 0.05 |"),
            std::string::npos);
}

std::string ReadFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

// `quadland config SCENE --seed N > t.yaml; quadland land t.yaml` flies the trial of
// `quadland land SCENE --seed N`; returns the resolved text.
std::string ExpectResolvedRerunsTheTrial(const std::string& scene, int seed,
                                         const std::filesystem::path& dir) {
  const std::string t = (dir / "t.yaml").string();
  int status = -1;
  const std::string out =
      RunQuadland("config " + scene + " --seed " + std::to_string(seed) + " > " + t, &status);
  EXPECT_EQ(status, 0) << out;
  const std::string resolved = ReadFile(t);
  EXPECT_EQ(resolved.find("randomize"), std::string::npos) << resolved;
  EXPECT_NE(resolved.find("\nseed: " + std::to_string(seed) + "\n"), std::string::npos) << resolved;

  const std::string a = (dir / "a").string(), b = (dir / "b").string();
  RunQuadland("land " + t + " --out " + a, &status);
  const int status_a = status;
  RunQuadland("land " + scene + " --seed " + std::to_string(seed) + " --out " + b, &status);
  EXPECT_EQ(status_a, status);
  const std::string trace = ReadFile(b + "/trace.csv");
  EXPECT_GT(trace.size(), 1000u);
  EXPECT_TRUE(ReadFile(a + "/trace.csv") == trace)
      << scene << ": the resolved scene flew another trial";

  // Resolving a resolved scene changes nothing.
  EXPECT_EQ(RunQuadland("config " + t, &status), resolved);
  EXPECT_EQ(status, 0);
  return resolved;
}

std::filesystem::path TempDir(const std::string& name) {
  const auto dir = std::filesystem::temp_directory_path() /
                   ("ql_config_cli_" + name + "_" + std::to_string(getpid()));
  std::filesystem::create_directories(dir);
  return dir;
}

TEST(ConfigCli, ResolvedSceneRerunsTheTrialExactly) {
  const auto dir = TempDir("windy");
  ExpectResolvedRerunsTheTrial(kSrc + "/scenes/sweep_windy.yaml", 5, dir);
  // A sweep of a resolved scene is refused.
  int status = -1;
  const std::string sweep = RunQuadland(
      "sweep " + (dir / "t.yaml").string() + " --trials 1 --out " + (dir / "s").string(), &status);
  EXPECT_EQ(status, 2) << sweep;
  EXPECT_NE(sweep.find("key 'seed'"), std::string::npos) << sweep;
  RunQuadland("config", &status);
  EXPECT_EQ(status, 2);
  std::filesystem::remove_all(dir);
}

// The faults are dumped from their table: `select` and every written fault, so the resolved
// scene injects the drawn fault at its drawn time.
TEST(ConfigCli, ResolvedFaultSceneRerunsTheTrialExactly) {
  const auto dir = TempDir("faults");
  const std::string resolved =
      ExpectResolvedRerunsTheTrial(kSrc + "/scenes/sweep_faults.yaml", 5, dir);
  EXPECT_NE(resolved.find("\n  select: "), std::string::npos) << resolved;
  EXPECT_NE(resolved.find("\n  link_loss:"), std::string::npos) << resolved;
  std::filesystem::remove_all(dir);
}

}  // namespace
