// The replay's event log (see replay_events.h).
#include "onboard/replay_events.h"

#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <sstream>
#include <stdexcept>

namespace quadland::onboard {
namespace {

std::vector<std::string> Split(const std::string& line) {
  std::vector<std::string> out;
  std::stringstream ss(line);
  std::string f;
  while (std::getline(ss, f, ',')) out.push_back(f);
  if (!line.empty() && line.back() == ',') out.emplace_back();
  return out;
}

int HexDigit(char c) {
  if (c >= '0' && c <= '9') return c - '0';
  if (c >= 'a' && c <= 'f') return c - 'a' + 10;
  if (c >= 'A' && c <= 'F') return c - 'A' + 10;
  return -1;
}

}  // namespace

std::vector<ReplayEvent> LoadReplayEvents(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw std::invalid_argument(path + ": cannot read the event log");
  std::vector<ReplayEvent> events;
  std::string line;
  int n = 0;
  double last_t = -INFINITY;
  while (std::getline(in, line)) {
    ++n;
    const std::string where = path + ":" + std::to_string(n) + ": ";
    if (line.empty()) continue;
    const std::vector<std::string> f = Split(line);
    auto number = [&](std::size_t i, const char* name) {
      const char* s = f[i].c_str();
      char* end = nullptr;
      errno = 0;
      const double v = std::strtod(s, &end);
      if (f[i].empty() || *end != '\0' || errno == ERANGE || !std::isfinite(v)) {
        throw std::invalid_argument(where + name + " = '" + f[i] + "' is not a finite number");
      }
      return v;
    };
    ReplayEvent e;
    std::size_t want = 0;
    if (f[0] == "mav") {
      e.kind = ReplayEvent::Kind::kMavlink;
      want = 3;
    } else if (f[0] == "frame") {
      e.kind = ReplayEvent::Kind::kFrame;
      want = 4;
    } else if (f[0] == "tick") {
      e.kind = ReplayEvent::Kind::kTick;
      want = 2;
    } else {
      throw std::invalid_argument(where + "unknown event '" + f[0] +
                                  "' (expected mav, frame or tick)");
    }
    if (f.size() != want) {
      throw std::invalid_argument(where + f[0] + " takes " + std::to_string(want) +
                                  " fields, the line has " + std::to_string(f.size()));
    }
    e.t = number(1, "t");
    if (e.t < last_t) throw std::invalid_argument(where + "time runs back");
    last_t = e.t;
    if (e.kind == ReplayEvent::Kind::kFrame) {
      e.t_capture = number(2, "t_capture");
      e.t_exposure_end = number(3, "t_exposure_end");
      if (!(e.t_capture <= e.t_exposure_end && e.t_exposure_end <= e.t)) {
        throw std::invalid_argument(where + "needs t_capture <= t_exposure_end <= t");
      }
    } else if (e.kind == ReplayEvent::Kind::kMavlink) {
      const std::string& h = f[2];
      if (h.empty() || h.size() % 2 != 0 || h.size() > 2 * 280) {
        throw std::invalid_argument(where + "the frame must be 1..280 bytes of hex");
      }
      for (std::size_t i = 0; i < h.size(); i += 2) {
        const int a = HexDigit(h[i]), b = HexDigit(h[i + 1]);
        if (a < 0 || b < 0) throw std::invalid_argument(where + "bad hex digit");
        e.bytes.push_back(static_cast<std::uint8_t>(a * 16 + b));
      }
    }
    events.push_back(std::move(e));
  }
  if (events.empty()) throw std::invalid_argument(path + ": no events");
  return events;
}

}  // namespace quadland::onboard
