#include "sim/vehicle.h"

namespace quadland::sim {

using config::Range;

double GearBottomZ(const VehicleParams& v) { return v.p_B_C.z() - v.gear.drop; }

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
