#include "app/sweep_report.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <map>
#include <set>
#include <sstream>

#include "sim/board_texture.h"
#include "sim/sweep.h"

namespace quadland::app {
namespace {

using nlohmann::json;
using sim::Outcome;
using sim::TrialResult;

std::string Esc(const std::string& s) {
  std::string o;
  for (char c : s) {
    switch (c) {
      case '&':
        o += "&amp;";
        break;
      case '<':
        o += "&lt;";
        break;
      case '>':
        o += "&gt;";
        break;
      case '"':
        o += "&quot;";
        break;
      case '\'':
        o += "&#39;";
        break;
      default:
        o += c;
    }
  }
  return o;
}

std::string Fmt(double v, int digits) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*f", digits, v);
  return buf;
}

// A number of the summary (nested keys), nullopt when absent or null.
std::optional<double> SummaryNumber(const json& s, std::initializer_list<const char*> path) {
  const json* j = &s;
  for (const char* k : path) {
    if (!j->is_object() || !j->contains(k)) return std::nullopt;
    j = &(*j)[k];
  }
  if (!j->is_number()) return std::nullopt;
  return j->get<double>();
}

std::string SummaryMm(const json& s, const char* key, const char* stat) {
  const auto v = SummaryNumber(s, {key, stat});
  return v ? Fmt(1000.0 * *v, 1) + " mm" : "-";
}

const char* OutcomeColour(Outcome o) {
  switch (o) {
    case Outcome::kLandedOnTarget:
      return "#2e7d32";
    case Outcome::kLandedOffTarget:
      return "#ef6c00";
    case Outcome::kCrash:
      return "#c62828";
    case Outcome::kTimeout:
      return "#6a1b9a";
    case Outcome::kAbortedBoardLost:
      return "#1565c0";
  }
  return "#000";
}

bool Failed(const TrialResult& r) { return r.outcome != Outcome::kLandedOnTarget; }

// Round-number ticks covering [lo, hi], about n of them.
std::vector<double> NiceTicks(double lo, double hi, int n) {
  const double span = std::max(hi - lo, 1e-12);
  const double raw = span / n;
  const double mag = std::pow(10.0, std::floor(std::log10(raw)));
  double step = mag;
  for (double m : {1.0, 2.0, 5.0, 10.0}) {
    step = m * mag;
    if (step >= raw) break;
  }
  std::vector<double> t;
  for (double v = std::ceil(lo / step - 1e-9) * step; v <= hi + 1e-9 * span; v += step) {
    t.push_back(std::abs(v) < 1e-12 * span ? 0.0 : v);
  }
  return t;
}

std::string TickLabel(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%g", std::round(v * 1e6) / 1e6);
  return buf;
}

// A plot frame: data range to pixels.
struct Axes {
  double x0 = 0, x1 = 1, y0 = 0, y1 = 1;
  double w = 560, h = 300, ml = 58, mr = 16, mt = 12, mb = 42;
  double X(double x) const { return ml + (x - x0) / (x1 - x0) * (w - ml - mr); }
  double Y(double y) const { return h - mb - (y - y0) / (y1 - y0) * (h - mt - mb); }
};

std::string AxesSvg(const Axes& a, const std::string& xlabel, const std::string& ylabel,
                    bool y_percent) {
  std::ostringstream o;
  o << "<rect class=\"frame\" x=\"" << a.ml << "\" y=\"" << a.mt << "\" width=\""
    << a.w - a.ml - a.mr << "\" height=\"" << a.h - a.mt - a.mb << "\"/>";
  for (double t : NiceTicks(a.x0, a.x1, 6)) {
    o << "<line class=\"grid\" x1=\"" << Fmt(a.X(t), 1) << "\" x2=\"" << Fmt(a.X(t), 1)
      << "\" y1=\"" << a.mt << "\" y2=\"" << a.h - a.mb << "\"/><text class=\"tick\" x=\""
      << Fmt(a.X(t), 1) << "\" y=\"" << a.h - a.mb + 14 << "\" text-anchor=\"middle\">"
      << TickLabel(t) << "</text>";
  }
  for (double t : NiceTicks(a.y0, a.y1, 5)) {
    o << "<line class=\"grid\" x1=\"" << a.ml << "\" x2=\"" << a.w - a.mr << "\" y1=\""
      << Fmt(a.Y(t), 1) << "\" y2=\"" << Fmt(a.Y(t), 1) << "\"/><text class=\"tick\" x=\""
      << a.ml - 5 << "\" y=\"" << Fmt(a.Y(t) + 4, 1) << "\" text-anchor=\"end\">"
      << (y_percent ? TickLabel(100 * t) + " %" : TickLabel(t)) << "</text>";
  }
  o << "<text class=\"label\" x=\"" << 0.5 * (a.ml + a.w - a.mr) << "\" y=\"" << a.h - 6
    << "\" text-anchor=\"middle\">" << Esc(xlabel) << "</text><text class=\"label\" transform=\""
    << "translate(14," << 0.5 * (a.mt + a.h - a.mb) << ") rotate(-90)\" text-anchor=\"middle\">"
    << Esc(ylabel) << "</text>";
  return o.str();
}

std::string SvgOpen(double w, double h, const std::string& cls) {
  std::ostringstream o;
  o << "<svg class=\"" << cls << "\" viewBox=\"0 0 " << w << " " << h << "\" width=\"" << w
    << "\" height=\"" << h << "\" role=\"img\">";
  return o.str();
}

// ---- sections ----

std::string SummarySection(const ReportInput& in) {
  const json& s = in.summary;
  std::ostringstream o;
  const auto rate = SummaryNumber(s, {"success", "rate"});
  const auto count = SummaryNumber(s, {"success", "count"});
  const auto trials = SummaryNumber(s, {"trials"});
  std::string wilson = "-";
  if (s.contains("success") && s["success"].contains("wilson95") &&
      s["success"]["wilson95"].is_array() && s["success"]["wilson95"].size() == 2) {
    wilson = Fmt(100 * s["success"]["wilson95"][0].get<double>(), 2) + " - " +
             Fmt(100 * s["success"]["wilson95"][1].get<double>(), 2) + " %";
  }
  o << "<section id=\"summary\"><h2>Summary</h2><div class=\"cards\">";
  o << "<div class=\"card big\"><div class=\"k\">success (landed on target)</div><div class=\"v\">"
    << (rate ? Fmt(100 * *rate, 2) + " %" : "-") << "</div><div class=\"k\">"
    << (count && trials ? Fmt(*count, 0) + " of " + Fmt(*trials, 0) + " trials" : "")
    << "</div><div class=\"k\">Wilson 95 % interval <b id=\"wilson\">" << wilson
    << "</b></div></div>";
  auto card = [&](const std::string& k, const std::string& v) {
    o << "<div class=\"card\"><div class=\"k\">" << Esc(k) << "</div><div class=\"v\">" << v
      << "</div></div>";
  };
  card("touchdown error p50 / p95",
       SummaryMm(s, "touchdown_error_m", "p50") + " / " + SummaryMm(s, "touchdown_error_m", "p95"));
  card("touchdown error p99 / max",
       SummaryMm(s, "touchdown_error_m", "p99") + " / " + SummaryMm(s, "touchdown_error_m", "max"));
  const auto t50 = SummaryNumber(s, {"time_to_land_s", "p50"});
  const auto t95 = SummaryNumber(s, {"time_to_land_s", "p95"});
  card("time to land p50 / p95",
       (t50 ? Fmt(*t50, 2) + " s" : "-") + " / " + (t95 ? Fmt(*t95, 2) + " s" : "-"));
  const auto planned = SummaryNumber(s, {"trials_planned"});
  const auto with_error = SummaryNumber(s, {"trials_with_error"});
  card("trials recorded / planned",
       (trials ? Fmt(*trials, 0) : "-") + " / " + (planned ? Fmt(*planned, 0) : "-") +
           (s.value("complete", false) ? " (complete)" : " (incomplete)"));
  card("trials that failed to run", with_error ? Fmt(*with_error, 0) : "-");
  card("target tolerance", Fmt(1000 * in.target_tolerance_m, 0) + " mm");
  o << "</div></section>";
  return o.str();
}

std::string CdfSection(const ReportInput& in) {
  std::vector<double> e;
  for (const TrialResult& r : in.records) {
    if (r.touchdown_error_m) e.push_back(1000.0 * *r.touchdown_error_m);
  }
  std::ostringstream o;
  o << "<section id=\"cdf\"><h2>Touchdown error CDF</h2>";
  if (e.empty()) return o.str() + "<p>No trial touched down.</p></section>";
  std::sort(e.begin(), e.end());
  const double p50 = *sim::Percentile(e, 0.5), p95 = *sim::Percentile(e, 0.95);
  Axes a;
  a.x1 = std::max(e.back() * 1.05, 1.0);
  const double tol = 1000.0 * in.target_tolerance_m;
  o << SvgOpen(a.w, a.h, "plot")
    << AxesSvg(a, "touchdown error [mm]",
               "fraction of trials "
               "that touched down",
               true);
  std::ostringstream pts;
  pts << Fmt(a.X(0), 1) << "," << Fmt(a.Y(0), 1);
  for (std::size_t i = 0; i < e.size(); ++i) {
    const double yb = static_cast<double>(i) / e.size(), ya = static_cast<double>(i + 1) / e.size();
    pts << " " << Fmt(a.X(e[i]), 2) << "," << Fmt(a.Y(yb), 2) << " " << Fmt(a.X(e[i]), 2) << ","
        << Fmt(a.Y(ya), 2);
  }
  pts << " " << Fmt(a.X(a.x1), 1) << "," << Fmt(a.Y(1), 1);
  o << "<polyline class=\"cdf\" points=\"" << pts.str() << "\"/>";
  int labels = 0;  // stacked down the plot so neighbouring lines' labels never overlap
  auto vline = [&](double x, const char* cls, const std::string& label) {
    if (x > a.x1) return;
    o << "<line class=\"" << cls << "\" x1=\"" << Fmt(a.X(x), 1) << "\" x2=\"" << Fmt(a.X(x), 1)
      << "\" y1=\"" << a.mt << "\" y2=\"" << a.h - a.mb << "\"/><text class=\"tick\" x=\""
      << Fmt(a.X(x) + 3, 1) << "\" y=\"" << a.mt + 26 + 14 * labels++ << "\">" << Esc(label)
      << "</text>";
  };
  vline(p50, "mark", "p50 " + Fmt(p50, 1) + " mm");
  vline(p95, "mark", "p95 " + Fmt(p95, 1) + " mm");
  vline(tol, "tol", "tolerance " + Fmt(tol, 0) + " mm");
  o << "</svg><p class=\"cap\">" << e.size() << " trials touched down (landed on or off target, "
    << "or crashed at contact); the target tolerance is " << Fmt(tol, 0) << " mm"
    << (tol > a.x1 ? " (beyond the plot)" : "") << ".</p></section>";
  return o.str();
}

// Board drawing in SVG user units of mm: x = -Y_G, y = -X_G (the sheet as printed).
std::string BoardShapes(const estimator::Board& b) {
  std::ostringstream o;
  const estimator::BoardSheet& sh = b.sheet;
  o << "<rect class=\"sheet\" x=\"" << Fmt(-1000 * (sh.centre_G.y() + 0.5 * sh.extent_y), 2)
    << "\" y=\"" << Fmt(-1000 * (sh.centre_G.x() + 0.5 * sh.extent_x), 2) << "\" width=\""
    << Fmt(1000 * sh.extent_y, 2) << "\" height=\"" << Fmt(1000 * sh.extent_x, 2) << "\"/>";
  for (const estimator::BoardMarker& m : b.markers) {
    if (!m.p_G) continue;
    const cv::Mat cells = sim::MarkerCells(m.id, b.dictionary);
    const double cell = 1000.0 * m.size / cells.cols;
    const double x0 = -1000.0 * (m.p_G->y() + 0.5 * m.size);
    const double y0 = -1000.0 * (m.p_G->x() + 0.5 * m.size);
    o << "<path class=\"marker\" d=\"";
    for (int r = 0; r < cells.rows; ++r) {
      for (int c = 0; c < cells.cols; ++c) {
        if (cells.at<std::uint8_t>(r, c)) continue;
        o << "M" << Fmt(x0 + c * cell, 3) << " " << Fmt(y0 + r * cell, 3) << "h" << Fmt(cell, 3)
          << "v" << Fmt(cell, 3) << "h" << Fmt(-cell, 3) << "z";
      }
    }
    o << "\"><title>marker " << m.id << " (" << Fmt(1000 * m.size, 0) << " mm)</title></path>";
  }
  return o.str();
}

struct View {
  double x0, y0, w, h;  // SVG mm
};

std::string BoardView(const ReportInput& in, const View& v, double px_w, const std::string& id,
                      double cep_mm) {
  const double px_h = px_w * v.h / v.w;
  const double r = 0.006 * v.w;  // point radius [mm]
  std::ostringstream o;
  o << "<svg class=\"board\" id=\"" << id << "\" viewBox=\"" << Fmt(v.x0, 2) << " " << Fmt(v.y0, 2)
    << " " << Fmt(v.w, 2) << " " << Fmt(v.h, 2) << "\" width=\"" << Fmt(px_w, 0) << "\" height=\""
    << Fmt(px_h, 0) << "\" role=\"img\" style=\"--sw:" << Fmt(0.002 * v.w, 4) << "px\">";
  o << "<rect class=\"ground\" x=\"" << Fmt(v.x0, 2) << "\" y=\"" << Fmt(v.y0, 2) << "\" width=\""
    << Fmt(v.w, 2) << "\" height=\"" << Fmt(v.h, 2) << "\"/>";
  if (in.board) o << BoardShapes(*in.board);
  const double tol = 1000.0 * in.target_tolerance_m;
  o << "<circle class=\"tolc\" cx=\"0\" cy=\"0\" r=\"" << Fmt(tol, 2) << "\"/>";
  if (cep_mm > 0) {
    o << "<circle class=\"cep\" cx=\"0\" cy=\"0\" r=\"" << Fmt(cep_mm, 3) << "\"/>";
  }
  const double k = 0.02 * v.w;
  o << "<path class=\"ref\" d=\"M" << Fmt(-k, 3) << " 0H" << Fmt(k, 3) << "M0 " << Fmt(-k, 3) << "V"
    << Fmt(k, 3) << "\"/>";
  for (const TrialResult& t : in.records) {
    if (!t.touchdown_xy_D_m) continue;
    const double x = -1000.0 * (*t.touchdown_xy_D_m)[1], y = -1000.0 * (*t.touchdown_xy_D_m)[0];
    o << "<circle class=\"td\" data-trial=\"" << t.index << "\" cx=\"" << Fmt(x, 3) << "\" cy=\""
      << Fmt(y, 3) << "\" r=\"" << Fmt(r, 3) << "\" fill=\"" << OutcomeColour(t.outcome)
      << "\"><title>trial " << t.index << " (seed " << t.seed << "): " << OutcomeName(t.outcome)
      << ", " << Fmt(1000 * t.touchdown_error_m.value_or(0), 1) << " mm</title></circle>";
  }
  o << "</svg>";
  return o.str();
}

std::string TouchdownSection(const ReportInput& in) {
  double lo_x = -60, hi_x = 60, lo_y = -60, hi_y = 60, r_max = 0;
  if (in.board) {
    const auto& sh = in.board->sheet;
    lo_x = std::min(lo_x, -1000 * (sh.centre_G.y() + 0.5 * sh.extent_y));
    hi_x = std::max(hi_x, -1000 * (sh.centre_G.y() - 0.5 * sh.extent_y));
    lo_y = std::min(lo_y, -1000 * (sh.centre_G.x() + 0.5 * sh.extent_x));
    hi_y = std::max(hi_y, -1000 * (sh.centre_G.x() - 0.5 * sh.extent_x));
  }
  std::vector<double> errs;
  for (const TrialResult& t : in.records) {
    if (!t.touchdown_xy_D_m) continue;
    const double x = -1000.0 * (*t.touchdown_xy_D_m)[1], y = -1000.0 * (*t.touchdown_xy_D_m)[0];
    lo_x = std::min(lo_x, x);
    hi_x = std::max(hi_x, x);
    lo_y = std::min(lo_y, y);
    hi_y = std::max(hi_y, y);
    errs.push_back(std::hypot(x, y));
  }
  const double pad = 10.0;
  const View whole{lo_x - pad, lo_y - pad, hi_x - lo_x + 2 * pad, hi_y - lo_y + 2 * pad};
  // The zoom: the target area, out to the 99th percentile error (10 to 60 mm).
  if (!errs.empty()) r_max = *sim::Percentile(errs, 0.99);
  const double zr = std::clamp(1.25 * r_max, 10.0, 60.0);
  const View zoom{-zr, -zr, 2 * zr, 2 * zr};
  const double cep =
      in.summary.contains("touchdown_error_m")
          ? 1000.0 * SummaryNumber(in.summary, {"touchdown_error_m", "cep50"}).value_or(0.0)
          : 0.0;
  std::ostringstream o;
  o << "<section id=\"touchdown\"><h2>Touchdown points over the board</h2><div class=\"row\">"
    << "<figure>" << BoardView(in, whole, 420, "board-whole", cep)
    << "<figcaption>the sheet as printed (top = +X<sub>G</sub>, left = +Y<sub>G</sub>)"
    << (in.board ? ", " + Esc(in.board->dictionary.name) : std::string(": board not found"))
    << "</figcaption></figure><figure>" << BoardView(in, zoom, 420, "board-zoom", cep)
    << "<figcaption>zoom: &plusmn;" << Fmt(zr, 0) << " mm around the reference point; dashed: "
    << "target tolerance " << Fmt(1000 * in.target_tolerance_m, 0) << " mm, dotted: CEP50 "
    << Fmt(cep, 1) << " mm</figcaption></figure></div><p class=\"cap\">" << errs.size()
    << " touchdown points; colour = outcome (below); hover a point for its trial.</p></section>";
  return o.str();
}

std::string OutcomeSection(const ReportInput& in) {
  std::map<Outcome, int> n;
  for (const TrialResult& r : in.records) ++n[r.outcome];
  std::ostringstream o;
  o << "<section id=\"outcomes\"><h2>Outcomes</h2><table class=\"outcomes\"><tr><th>outcome</th>"
    << "<th>trials</th><th>share</th><th></th></tr>";
  const double total = std::max<std::size_t>(in.records.size(), 1);
  for (Outcome oc : sim::kAllOutcomes) {
    const double share = n[oc] / total;
    o << "<tr data-outcome=\"" << OutcomeName(oc)
      << "\"><td><span class=\"sw\" style=\"background:" << OutcomeColour(oc) << "\"></span>"
      << OutcomeName(oc) << "</td><td class=\"num\">" << n[oc] << "</td><td class=\"num\">"
      << Fmt(100 * share, 1)
      << " %</td><td class=\"barcell\"><div class=\"bar\" style=\"width:" << Fmt(100 * share, 2)
      << "%;background:" << OutcomeColour(oc) << "\"></div></td></tr>";
  }
  o << "</table></section>";
  return o.str();
}

std::string RerunCommand(const ReportInput& in, const TrialResult& r) {
  return "quadland land " + in.scene_command_path + " --seed " + std::to_string(r.seed) +
         " --out rerun/trial-" + std::to_string(r.index);
}

std::string WorstSection(const ReportInput& in) {
  std::vector<const TrialResult*> order;
  for (const TrialResult& r : in.records) order.push_back(&r);
  const double inf = std::numeric_limits<double>::infinity();
  std::stable_sort(order.begin(), order.end(), [&](const TrialResult* a, const TrialResult* b) {
    if (Failed(*a) != Failed(*b)) return Failed(*a);
    const double ea = a->touchdown_error_m.value_or(inf), eb = b->touchdown_error_m.value_or(inf);
    if (ea != eb) return ea > eb;
    return a->index < b->index;
  });
  if (order.size() > 10) order.resize(10);
  std::ostringstream o;
  o << "<section id=\"worst\"><h2>Worst " << order.size() << " trials</h2><p class=\"cap\">"
    << "Failures first, then by touchdown error. A trial's seed reruns it: run the command from "
    << "the directory the sweep was run in.</p><table class=\"worst\"><tr><th>#</th><th>trial</th>"
    << "<th>seed</th><th>outcome</th><th>touchdown error</th><th>time to land</th>"
    << "<th>rerun</th></tr>";
  int rank = 0;
  for (const TrialResult* r : order) {
    o << "<tr data-trial=\"" << r->index << "\"><td class=\"num\">" << ++rank
      << "</td><td class=\"num\">" << r->index << "</td><td class=\"num\">" << r->seed
      << "</td><td><span class=\"sw\" style=\"background:" << OutcomeColour(r->outcome)
      << "\"></span>" << OutcomeName(r->outcome)
      << (r->error.empty() ? "" : " (" + Esc(r->error) + ")") << "</td><td class=\"num\">"
      << (r->touchdown_error_m ? Fmt(1000 * *r->touchdown_error_m, 1) + " mm" : "-")
      << "</td><td class=\"num\">" << (r->time_to_land_s ? Fmt(*r->time_to_land_s, 2) + " s" : "-")
      << "</td><td><code>" << Esc(RerunCommand(in, *r)) << "</code></td></tr>";
  }
  o << "</table></section>";
  return o.str();
}

struct Bin {
  std::string label;
  double lo = 0, hi = 0;
  int n = 0, failed = 0;
};

// Bins of one sampled parameter: each value its own bin when there are at most 8, else 10 equal
// bins over [min, max] (the last one closed).
std::vector<Bin> BinParameter(const std::vector<std::pair<double, bool>>& v) {
  std::set<double> distinct;
  for (const auto& p : v) distinct.insert(p.first);
  std::vector<Bin> bins;
  if (distinct.size() <= 8) {
    for (double d : distinct) bins.push_back({TickLabel(d), d, d, 0, 0});
    for (const auto& [x, f] : v) {
      for (Bin& b : bins) {
        if (b.lo == x) {
          ++b.n;
          b.failed += f;
        }
      }
    }
    return bins;
  }
  const double lo = *distinct.begin(), hi = *distinct.rbegin(), w = (hi - lo) / 10.0;
  for (int k = 0; k < 10; ++k) bins.push_back({"", lo + k * w, lo + (k + 1) * w, 0, 0});
  for (const auto& [x, f] : v) {
    const int k = std::clamp(static_cast<int>((x - lo) / w), 0, 9);
    ++bins[k].n;
    bins[k].failed += f;
  }
  return bins;
}

std::string ParameterChart(const std::string& key, const std::vector<Bin>& bins) {
  Axes a;
  a.w = 330;
  a.h = 190;
  a.ml = 50;
  a.mb = 46;
  a.x0 = 0;
  a.x1 = static_cast<double>(bins.size());
  double top = 0.02;
  std::vector<sim::Interval> ci;
  for (const Bin& b : bins) {
    ci.push_back(b.n > 0 ? sim::WilsonInterval(b.failed, b.n) : sim::Interval{0, 0});
    top = std::max(top, ci.back().hi);
  }
  a.y1 = NiceTicks(0, top, 4).back() < top ? top * 1.1 : NiceTicks(0, top, 4).back();
  std::ostringstream o;
  o << "<figure class=\"param\">" << SvgOpen(a.w, a.h, "plot");
  o << "<rect class=\"frame\" x=\"" << a.ml << "\" y=\"" << a.mt << "\" width=\""
    << a.w - a.ml - a.mr << "\" height=\"" << a.h - a.mt - a.mb << "\"/>";
  for (double t : NiceTicks(0, a.y1, 4)) {
    o << "<line class=\"grid\" x1=\"" << a.ml << "\" x2=\"" << a.w - a.mr << "\" y1=\""
      << Fmt(a.Y(t), 1) << "\" y2=\"" << Fmt(a.Y(t), 1) << "\"/><text class=\"tick\" x=\""
      << a.ml - 4 << "\" y=\"" << Fmt(a.Y(t) + 4, 1) << "\" text-anchor=\"end\">"
      << TickLabel(100 * t) << " %</text>";
  }
  for (std::size_t k = 0; k < bins.size(); ++k) {
    const Bin& b = bins[k];
    const double rate = b.n ? static_cast<double>(b.failed) / b.n : 0.0;
    const double x = a.X(static_cast<double>(k) + 0.15), bw = a.X(0.7) - a.X(0);
    const std::string range =
        b.label.empty() ? "[" + TickLabel(b.lo) + ", " + TickLabel(b.hi) + ")" : b.label;
    o << "<g><title>" << Esc(key) << " " << range << ": " << b.failed << " of " << b.n
      << " failed</title><rect class=\"fbar\" x=\"" << Fmt(x, 1) << "\" y=\"" << Fmt(a.Y(rate), 1)
      << "\" width=\"" << Fmt(bw, 1) << "\" height=\"" << Fmt(a.Y(0) - a.Y(rate), 1) << "\"/>";
    if (b.n > 0) {
      const double cx = x + 0.5 * bw;
      o << "<line class=\"ci\" x1=\"" << Fmt(cx, 1) << "\" x2=\"" << Fmt(cx, 1) << "\" y1=\""
        << Fmt(a.Y(ci[k].lo), 1) << "\" y2=\"" << Fmt(a.Y(std::min(ci[k].hi, a.y1)), 1) << "\"/>";
    }
    o << "<text class=\"tick small\" x=\"" << Fmt(x + 0.5 * bw, 1) << "\" y=\"" << a.h - a.mb + 11
      << "\" text-anchor=\"middle\">" << b.n << "</text></g>";
  }
  if (bins.front().label.empty()) {
    o << "<text class=\"tick\" x=\"" << a.ml << "\" y=\"" << a.h - a.mb + 25 << "\">"
      << TickLabel(bins.front().lo) << "</text><text class=\"tick\" x=\"" << a.w - a.mr << "\" y=\""
      << a.h - a.mb + 25 << "\" text-anchor=\"end\">" << TickLabel(bins.back().hi) << "</text>";
  } else {
    for (std::size_t k = 0; k < bins.size(); ++k) {
      o << "<text class=\"tick\" x=\"" << Fmt(a.X(k + 0.5), 1) << "\" y=\"" << a.h - a.mb + 25
        << "\" text-anchor=\"middle\">" << Esc(bins[k].label) << "</text>";
    }
  }
  o << "<text class=\"label\" x=\"" << 0.5 * (a.ml + a.w - a.mr) << "\" y=\"" << a.h - 4
    << "\" text-anchor=\"middle\">" << Esc(key) << "</text></svg></figure>";
  return o.str();
}

std::string ParameterSection(const ReportInput& in) {
  std::map<std::string, std::vector<std::pair<double, bool>>> by_key;
  for (const TrialResult& r : in.records) {
    for (const auto& [k, v] : r.sampled.items()) {
      if (v.is_number() || v.is_boolean()) {
        by_key[k].push_back(
            {v.is_boolean() ? (v.get<bool>() ? 1.0 : 0.0) : v.get<double>(), Failed(r)});
      }
    }
  }
  std::ostringstream o;
  o << "<section id=\"parameters\"><h2>Failure rate against each sampled parameter</h2>"
    << "<p class=\"cap\">Failure = any outcome but landed_on_target. Bars: failed / trials in the "
    << "bin (trial count under each bar), whiskers: Wilson 95 % interval.</p><div "
       "class=\"params\">";
  if (by_key.empty()) o << "<p>The scene samples no parameter.</p>";
  for (const auto& [k, v] : by_key) o << ParameterChart(k, BinParameter(v));
  o << "</div></section>";
  return o.str();
}

const char* kStyle = R"(
body{font-family:"DejaVu Sans",Arial,sans-serif;margin:24px;color:#222;background:#fafafa}
h1{font-size:22px;margin:0 0 4px}h2{font-size:17px;margin:28px 0 8px;border-bottom:1px solid #ccc}
.meta{color:#555;font-size:13px}.note{color:#a04000}
.cards{display:flex;flex-wrap:wrap;gap:10px}.card{background:#fff;border:1px solid #ddd;
border-radius:6px;padding:8px 12px;min-width:170px}.card .k{font-size:12px;color:#666}
.card .v{font-size:18px;font-weight:bold}.card.big .v{font-size:28px;color:#2e7d32}
svg{background:#fff;border:1px solid #ddd}.frame{fill:none;stroke:#888}
.grid{stroke:#eee}.tick{font-size:11px;fill:#444}.tick.small{font-size:9px}
.label{font-size:12px;fill:#222}.cdf{fill:none;stroke:#1565c0;stroke-width:2}
.mark{stroke:#555;stroke-dasharray:4 3}.tol{stroke:#2e7d32;stroke-dasharray:6 3}
.row{display:flex;flex-wrap:wrap;gap:16px}figure{margin:0}figcaption,.cap{font-size:12px;color:#555}
.ground{fill:#d8d8d0}.sheet{fill:#fff}.marker{fill:#111}
.tolc{fill:none;stroke:#2e7d32;stroke-width:var(--sw);stroke-dasharray:calc(4*var(--sw))}
.cep{fill:none;stroke:#1565c0;stroke-width:var(--sw);stroke-dasharray:var(--sw)}
.ref{stroke:#c62828;stroke-width:var(--sw)}.td{stroke:#fff;stroke-width:calc(0.3*var(--sw));opacity:.85}
.td.hl{stroke:#000;stroke-width:calc(2*var(--sw));opacity:1}
table{border-collapse:collapse;background:#fff;font-size:13px}td,th{border:1px solid #ddd;padding:3px 8px;
text-align:left}.num{text-align:right}.sw{display:inline-block;width:10px;height:10px;margin-right:6px}
.barcell{width:240px}.bar{height:10px}tr.hl{background:#fff3c4}code{font-size:12px}
.params{display:flex;flex-wrap:wrap;gap:10px}.fbar{fill:#c62828;opacity:.8}.ci{stroke:#222}
)";

// Hovering a worst-trial row marks its touchdown point.
const char* kScript = R"(
document.querySelectorAll('table.worst tr[data-trial]').forEach(function (row) {
  var pts = document.querySelectorAll('circle.td[data-trial="' + row.dataset.trial + '"]');
  row.addEventListener('mouseenter', function () {
    row.classList.add('hl');
    pts.forEach(function (p) { p.classList.add('hl'); });
  });
  row.addEventListener('mouseleave', function () {
    row.classList.remove('hl');
    pts.forEach(function (p) { p.classList.remove('hl'); });
  });
});
)";

}  // namespace

std::string SweepReportHtml(const ReportInput& in) {
  const json& s = in.summary;
  const std::string scene = s.value("scene", std::string("?"));
  std::ostringstream o;
  o << "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
    << "<meta name=\"viewport\" content=\"width=device-width\"><title>quadland sweep report: "
    << Esc(scene) << "</title><style>" << kStyle << "</style></head><body>";
  o << "<h1>quadland sweep report</h1><div class=\"meta\">scene <b>" << Esc(scene)
    << "</b> &middot; sweep " << Esc(in.sweep_dir) << " &middot; base seed "
    << (s.contains("base_seed") ? s["base_seed"].dump() : "?") << " &middot; shard "
    << Esc(s.value("shard", std::string("?"))) << " &middot; "
    << Esc(s.value("scene_hash", std::string(""))) << "</div>";
  if (!in.note.empty()) o << "<p class=\"note\">" << Esc(in.note) << "</p>";
  o << SummarySection(in) << CdfSection(in) << TouchdownSection(in) << OutcomeSection(in)
    << WorstSection(in) << ParameterSection(in);
  o << "<script>" << kScript << "</script></body></html>\n";
  return o.str();
}

}  // namespace quadland::app
