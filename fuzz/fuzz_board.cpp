// Board files (estimator/board.h): any text is a Board or a ConfigError.
#include <cstddef>
#include <cstdint>
#include <string>

#include "common/config.h"
#include "estimator/board.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  try {
    const quadland::estimator::Board b = quadland::estimator::ParseBoard(text, "fuzz.board");
    if (b.markers.empty()) __builtin_trap();  // the parser promises at least one marker
    for (const auto& m : b.markers) {
      if (m.id < 0 || m.id >= b.dictionary.size) __builtin_trap();  // ids are the dictionary's
      if (m.p_G) (void)m.CornersG();
    }
    // An accepted board dumps to text that parses back to the same dump.
    const std::string dump = quadland::estimator::DumpBoard(b);
    if (quadland::estimator::DumpBoard(quadland::estimator::ParseBoard(dump, "dump")) != dump) {
      __builtin_trap();
    }
  } catch (const quadland::config::ConfigError&) {
  }
  return 0;
}
