// quadland dynamics SCENE --inputs U.csv --out TRAJ.csv (SPEC §7): open-loop Bullet dynamics from
// a table of inputs. No autopilot, noise, wind or contact: the vehicle of the scene, at the
// scene's initial state (level, initial.yaw, motors' U imposed directly), stepped at
// physics.rate.
//
// Input CSV: a header line `t,U1,U2,U3,U4`, then one row per change of input, t [s] strictly
// increasing and starting at 0, U1 [N], U2..U4 [N m]. Row k's U is held over [t_k, t_{k+1});
// the run ends at the last row's t (whose U is therefore not applied). A step uses the row in
// force at the step's start time. `#` lines and blank lines are ignored. Any other content is a
// usage error naming the file and line (exit 2).
//
// Output CSV, one row per physics step including t = 0:
//   t, x, y, z [m] (CM in G), roll, pitch, yaw [rad] (Z-Y-X), vx, vy, vz [m/s] (G),
//   p, q, r [rad/s] (B), qw, qx, qy, qz (R_G_B), U1..U4 [N, N m], saturated (0/1: U outside
//   what the rotors can produce).
#include <cmath>
#include <cstdio>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "app/commands.h"
#include "sim/dynamics.h"
#include "sim/scene.h"

namespace quadland::app {
namespace {

struct InputRow {
  double t;
  sim::Inputs U;
};

std::string Trim(const std::string& s) {
  const auto b = s.find_first_not_of(" \t\r");
  if (b == std::string::npos) return "";
  const auto e = s.find_last_not_of(" \t\r");
  return s.substr(b, e - b + 1);
}

[[noreturn]] void Bad(const std::string& file, int line, const std::string& what) {
  throw UsageError(file + ":" + std::to_string(line) + ": " + what);
}

std::vector<InputRow> ReadInputs(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw UsageError(path + ":0: cannot open the inputs file");
  std::vector<InputRow> rows;
  std::string line;
  int n = 0;
  bool header = false;
  constexpr double kMaxDuration = 36000.0;  // [s] same bound as a scene's duration
  while (std::getline(in, line)) {
    ++n;
    const std::string s = Trim(line);
    if (s.empty() || s[0] == '#') continue;
    std::vector<std::string> cells;
    std::stringstream ss(s);
    std::string c;
    while (std::getline(ss, c, ',')) cells.push_back(Trim(c));
    if (!s.empty() && s.back() == ',') cells.push_back("");
    if (!header) {
      if (cells != std::vector<std::string>{"t", "U1", "U2", "U3", "U4"}) {
        Bad(path, n, "expected the header 't,U1,U2,U3,U4', got '" + s + "'");
      }
      header = true;
      continue;
    }
    if (cells.size() != 5) {
      Bad(path, n,
          "expected 5 comma-separated numbers (t,U1,U2,U3,U4), got " +
              std::to_string(cells.size()) + " fields");
    }
    double v[5];
    for (int i = 0; i < 5; ++i) {
      std::size_t used = 0;
      try {
        v[i] = std::stod(cells[i], &used);
      } catch (const std::exception&) {
        used = 0;
      }
      if (cells[i].empty() || used != cells[i].size() || !std::isfinite(v[i])) {
        Bad(path, n,
            "field " + std::to_string(i + 1) + " '" + cells[i] + "' is not a finite number");
      }
    }
    if (std::abs(v[1]) > 1e4 || std::abs(v[2]) > 1e4 || std::abs(v[3]) > 1e4 ||
        std::abs(v[4]) > 1e4) {
      Bad(path, n, "|U| must be at most 1e4 (N or N m)");
    }
    if (rows.empty() && v[0] != 0.0) Bad(path, n, "the first row must have t = 0");
    if (!rows.empty() && !(v[0] > rows.back().t)) {
      Bad(path, n, "t must increase strictly from row to row");
    }
    if (v[0] > kMaxDuration) Bad(path, n, "t must be at most 36000 s");
    rows.push_back({v[0], {v[1], v[2], v[3], v[4]}});
  }
  if (!header) Bad(path, n, "empty inputs file: expected the header 't,U1,U2,U3,U4'");
  if (rows.size() < 2) Bad(path, n, "need at least two rows (the last row's t ends the run)");
  return rows;
}

}  // namespace

int RunDynamics(const DynamicsOptions& o) {
  const sim::Scene scene = sim::LoadScene(o.scene);
  const std::vector<InputRow> rows = ReadInputs(o.inputs);

  sim::WorldParams world = scene.World();
  world.contact = false;
  sim::VehicleSim vehicle(scene.vehicle, world);
  vehicle.SetState(scene.Initial());

  std::FILE* f = std::fopen(o.out.c_str(), "w");
  if (!f) throw UsageError(o.out + ": cannot write the output file");
  std::fprintf(f, "t,x,y,z,roll,pitch,yaw,vx,vy,vz,p,q,r,qw,qx,qy,qz,U1,U2,U3,U4,saturated\n");
  auto write = [&](const sim::VehicleState& s) {
    const Euler e = EulerFromRotation(s.R_G_B);
    std::fprintf(f,
                 "%.6f,%.9g,%.9g,%.9g,%.9g,%.9g,%.9g,%.9g,%.9g,%.9g,%.9g,%.9g,%.9g,%.9g,%.9g,%.9g,"
                 "%.9g,%.9g,%.9g,%.9g,%.9g,%d\n",
                 s.t, s.p_G_B.x(), s.p_G_B.y(), s.p_G_B.z(), e.roll, e.pitch, e.yaw, s.v_G.x(),
                 s.v_G.y(), s.v_G.z(), s.w_B.x(), s.w_B.y(), s.w_B.z(), s.q_G_B.w(), s.q_G_B.x(),
                 s.q_G_B.y(), s.q_G_B.z(), s.U[0], s.U[1], s.U[2], s.U[3], s.saturated ? 1 : 0);
  };
  write(vehicle.state());
  const double dt = scene.dt();
  const double t_end = rows.back().t;
  // Step count from the end time; time of step k is k * dt (no accumulated rounding).
  const long steps = std::lround(std::floor(t_end / dt + 1e-9));
  std::size_t row = 0;
  bool diverged = false;
  for (long k = 0; k < steps; ++k) {
    const double t = k * dt;
    while (row + 1 < rows.size() && rows[row + 1].t <= t + 1e-9) ++row;
    vehicle.StepInputs(dt, rows[row].U, Vec3::Zero());
    write(vehicle.state());
    if (!vehicle.state().p_G_B.allFinite() || vehicle.state().p_G_B.norm() > 1e7) {
      diverged = true;
      break;
    }
  }
  const bool ok = std::fclose(f) == 0;
  if (!ok) throw std::runtime_error(o.out + ": write failed");
  if (diverged) {
    std::fprintf(stderr, "quadland dynamics: the state diverged (|p| > 1e7 m or not finite)\n");
    return 1;
  }
  return 0;
}

}  // namespace quadland::app
