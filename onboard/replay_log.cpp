// Reading the replay sidecar (see replay_log.h).
#include "onboard/replay_log.h"

#include <cmath>
#include <fstream>
#include <map>
#include <sstream>
#include <stdexcept>

namespace quadland::onboard {
namespace {

std::vector<std::string> SplitCsv(const std::string& line) {
  std::vector<std::string> out;
  std::string cell;
  std::istringstream in(line);
  while (std::getline(in, cell, ',')) out.push_back(cell);
  if (!line.empty() && line.back() == ',') out.emplace_back();
  return out;
}

}  // namespace

std::vector<AttitudeLogRow> LoadAttitudeLog(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw std::invalid_argument(path + ": cannot read the attitude log");
  auto fail = [&](int line, const std::string& why) {
    return std::invalid_argument(path + ":" + std::to_string(line) + ": " + why);
  };
  std::string line;
  if (!std::getline(in, line)) throw fail(1, "empty file (expected a header line)");
  if (!line.empty() && line.back() == '\r') line.pop_back();
  const std::vector<std::string> header = SplitCsv(line);
  std::map<std::string, std::size_t> col;
  for (std::size_t i = 0; i < header.size(); ++i) col[header[i]] = i;
  for (const char* need : {"t_capture", "prior_roll", "prior_pitch"}) {
    if (!col.count(need)) throw fail(1, std::string("no column '") + need + "' in the header");
  }
  const bool has_deliver = col.count("t_deliver") > 0;
  const bool has_frame = col.count("frame") > 0;
  std::vector<AttitudeLogRow> rows;
  int n = 1;
  while (std::getline(in, line)) {
    ++n;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line.empty()) continue;
    const std::vector<std::string> cells = SplitCsv(line);
    if (cells.size() != header.size()) {
      throw fail(n, std::to_string(cells.size()) + " columns, the header has " +
                        std::to_string(header.size()));
    }
    auto number = [&](const std::string& name) {
      const std::string& c = cells[col.at(name)];
      std::size_t used = 0;
      double v = NAN;
      try {
        v = std::stod(c, &used);
      } catch (const std::exception&) {
        used = 0;
      }
      if (used == 0 || used != c.size() || !std::isfinite(v)) {
        throw fail(n, name + " = '" + c + "' is not a finite number");
      }
      return v;
    };
    AttitudeLogRow r;
    r.t_capture = number("t_capture");
    r.roll = number("prior_roll");
    r.pitch = number("prior_pitch");
    r.t_deliver = has_deliver ? number("t_deliver") : r.t_capture;
    if (has_frame && number("frame") != static_cast<double>(rows.size())) {
      throw fail(n, "frame " + cells[col.at("frame")] + " out of order (expected " +
                        std::to_string(rows.size()) + ")");
    }
    if (std::abs(r.roll) > M_PI / 2 || std::abs(r.pitch) > M_PI / 2) {
      throw fail(n, "prior_roll/prior_pitch outside [-pi/2, pi/2] rad");
    }
    if (r.t_deliver < r.t_capture) throw fail(n, "t_deliver before t_capture");
    if (!rows.empty() &&
        (r.t_capture < rows.back().t_capture || r.t_deliver < rows.back().t_deliver)) {
      throw fail(n, "times go backwards");
    }
    rows.push_back(r);
  }
  if (rows.empty()) throw fail(n, "no rows");
  return rows;
}

}  // namespace quadland::onboard
