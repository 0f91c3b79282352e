#include "sim/vehicle.h"

#include <cmath>

namespace quadland::sim {

using config::Range;

double GearBottomZ(const VehicleParams& v) { return v.p_B_C.z() - v.gear.drop; }

const config::Schema<VehicleShapeParams>& VehicleShapeParamsSchema() {
  using S = VehicleShapeParams;
  static const config::Schema<S> schema = [] {
    config::Schema<S> s("vehicle shape");
    s.Vector("body", &S::body, "m", "(0, 2]", "body box extent along X_B, Y_B, Z_B (on the CM)");
    s.Number("arm_width", &S::arm_width, "m", "(0, 0.5]", "width of the arms");
    s.Number("rotor_radius", &S::rotor_radius, "m", "(0, 1]", "rotor disk radius");
    s.Number("rotor_height", &S::rotor_height, "m", "[-1, 1]", "the disks' height above the CM");
    return s;
  }();
  return schema;
}

std::vector<std::vector<Vec3>> VehicleSilhouette(const VehicleParams& v) {
  std::vector<std::vector<Vec3>> polys;
  const Vec3 h = 0.5 * v.shape.body;
  for (int axis = 0; axis < 3; ++axis) {
    const int a = (axis + 1) % 3, b = (axis + 2) % 3;
    for (const double side : {-1.0, 1.0}) {
      std::vector<Vec3> face;
      for (const auto& [sa, sb] : {std::pair{-1, -1}, {1, -1}, {1, 1}, {-1, 1}}) {
        Vec3 p;
        p[axis] = side * h[axis];
        p[a] = sa * h[a];
        p[b] = sb * h[b];
        face.push_back(p);
      }
      polys.push_back(face);
    }
  }
  const double l = v.rotors.l, w = 0.5 * v.shape.arm_width;
  constexpr int kDiskSides = 24;
  const Vec3 axes[4] = {Vec3::UnitX(), -Vec3::UnitY(), -Vec3::UnitX(), Vec3::UnitY()};
  for (const Vec3& dir : axes) {
    const Vec3 across = Vec3::UnitZ().cross(dir) * w;
    polys.push_back({across, dir * l + across, dir * l - across, -across});
    std::vector<Vec3> disk;
    for (int i = 0; i < kDiskSides; ++i) {
      const double a = 2.0 * M_PI * i / kDiskSides;
      disk.push_back(dir * l + v.shape.rotor_radius * Vec3(std::cos(a), std::sin(a), 0.0) +
                     Vec3(0.0, 0.0, v.shape.rotor_height));
    }
    polys.push_back(disk);
  }
  return polys;
}

VehicleParams ParseVehicle(config::Map& m) {
  VehicleParams v;
  // Mass and inertia are required: a vehicle without them is not a vehicle, and a silent default
  // would hide a typo. Everything else has the SPEC §3.3 default.
  v.mass = m.Number("mass", Range::Positive(100.0));
  v.inertia = m.Vec3("inertia", Range::Positive(100.0));

  config::Map r = m.SubMap("rotors");
  v.rotors.b = r.Number("thrust_coefficient", Range::Positive(1.0));
  v.rotors.d = r.Number("drag_coefficient", Range::Positive(1.0));
  v.rotors.l = r.Number("arm_length", Range::Positive(5.0));
  v.rotors.omega_min = r.Number("omega_min", 0.0, Range::NonNegative(1e5));
  v.rotors.omega_max = r.Number("omega_max", Range::Positive(1e5));
  if (!(v.rotors.omega_max > v.rotors.omega_min)) {
    r.Fail("omega_max", "must be greater than omega_min");
  }
  v.motor_time_constant = r.Number("motor_time_constant", 0.03, Range::NonNegative(1.0));
  r.Finish();

  v.linear_drag = m.Number("linear_drag", 0.1, Range::NonNegative(100.0));

  config::Map cam = m.SubMap("camera_mount");
  v.p_B_C = cam.Vec3("position", Range::Closed(-2.0, 2.0));
  if (!(v.p_B_C.z() < 0.0)) cam.Fail("position", "z must be < 0: the camera sits below the CM");
  cam.Finish();

  if (auto g = m.OptionalSubMap("landing_gear")) {
    v.gear.drop = g->Number("drop", v.gear.drop, {0.0, 0.5, true, false});
    v.gear.spread = g->Number("spread", v.gear.spread, Range::Positive(1.0));
    v.gear.foot_radius = g->Number("foot_radius", v.gear.foot_radius, Range::Positive(0.05));
    v.gear.friction = g->Number("friction", v.gear.friction, Range::Closed(0.0, 2.0));
    v.gear.restitution = g->Number("restitution", v.gear.restitution, Range::Closed(0.0, 1.0));
    if (v.gear.foot_radius > v.gear.drop) {
      g->Fail("foot_radius", "must not exceed drop (the feet hang below the camera)");
    }
    g->Finish();
  }

  if (auto sh = m.OptionalSubMap("shape")) v.shape = VehicleShapeParamsSchema().Parse(*sh);

  config::Map ap = m.SubMap("autopilot");
  v.autopilot = ParseAutopilotParams(ap);
  config::Map imu = m.SubMap("imu");
  v.imu = ParseImuParams(imu);
  if (auto b = m.OptionalSubMap("barometer")) v.barometer = ParseBarometerParams(*b);
  if (auto g = m.OptionalSubMap("gnss")) v.gnss = ParseGnssParams(*g);
  m.Finish();
  return v;
}

VehicleParams LoadVehicle(const std::string& path) {
  config::Map m = config::LoadYamlFile(path);
  return ParseVehicle(m);
}

}  // namespace quadland::sim
