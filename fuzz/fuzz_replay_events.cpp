// The replay's event log reader (onboard/replay_events.h, LoadReplayEvents): events or
// std::invalid_argument. The reader takes a path, so the input goes through a file.
#include <unistd.h>

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <stdexcept>
#include <string>

#include "onboard/replay_events.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using quadland::onboard::ReplayEvent;
  static const std::string path =
      "/tmp/quadland_fuzz_replay_" + std::to_string(::getpid()) + ".csv";
  std::FILE* f = std::fopen(path.c_str(), "wb");
  if (f == nullptr) return 0;
  std::fwrite(data, 1, size, f);
  std::fclose(f);
  try {
    const auto events = quadland::onboard::LoadReplayEvents(path);
    if (events.empty()) __builtin_trap();
    for (std::size_t i = 0; i < events.size(); ++i) {
      const ReplayEvent& e = events[i];
      if (!std::isfinite(e.t) || (i > 0 && e.t < events[i - 1].t)) __builtin_trap();
      if (e.kind == ReplayEvent::Kind::kFrame &&
          !(e.t_capture <= e.t_exposure_end && e.t_exposure_end <= e.t)) {
        __builtin_trap();
      }
    }
  } catch (const std::invalid_argument&) {
  }
  return 0;
}
