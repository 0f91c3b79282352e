// The replay's frames.csv reader (onboard/replay_log.h, LoadAttitudeLog): rows or
// std::invalid_argument. The reader takes a path, so the input goes through a file.
#include <unistd.h>

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <stdexcept>
#include <string>

#include "onboard/replay_log.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static const std::string path =
      "/tmp/quadland_fuzz_replay_" + std::to_string(::getpid()) + ".csv";
  std::FILE* f = std::fopen(path.c_str(), "wb");
  if (f == nullptr) return 0;
  std::fwrite(data, 1, size, f);
  std::fclose(f);
  try {
    const auto rows = quadland::onboard::LoadAttitudeLog(path);
    if (rows.empty()) __builtin_trap();
    for (std::size_t i = 0; i < rows.size(); ++i) {
      const auto& r = rows[i];
      if (!std::isfinite(r.t_capture) || !(r.t_deliver >= r.t_capture)) __builtin_trap();
      if (i > 0 && r.t_capture < rows[i - 1].t_capture) __builtin_trap();
    }
  } catch (const std::invalid_argument&) {
  }
  return 0;
}
