#include "sim/vehicle.h"

#include <cmath>

namespace quadland::sim {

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

const config::Schema<RotorParams>& RotorParamsSchema() {
  using R = RotorParams;
  static const config::Schema<R> schema = [] {
    config::Schema<R> s("rotor params");
    s.Number("thrust_coefficient", &R::b, "N s^2", "(0, 1]", "b: thrust per rotor speed squared")
        .Required();
    s.Number("drag_coefficient", &R::d, "N m s^2", "(0, 1]",
             "d: drag torque per rotor speed squared")
        .Required();
    s.Number("arm_length", &R::l, "m", "(0, 5]", "l: CM to each rotor axis").Required();
    s.Number("omega_min", &R::omega_min, "rad/s", "[0, 1e5]", "lowest rotor speed");
    s.Number("omega_max", &R::omega_max, "rad/s", "(0, 1e5]", "highest rotor speed").Required();
    s.Number("motor_time_constant", &R::motor_time_constant, "s", "[0, 1]",
             "first-order motor lag (0: none)");
    s.Rule({"omega_max"}, [](const R& r) {
      return r.omega_max > r.omega_min ? "" : "must be greater than omega_min";
    });
    return s;
  }();
  return schema;
}

const config::Schema<LandingGearParams>& LandingGearParamsSchema() {
  using G = LandingGearParams;
  static const config::Schema<G> schema = [] {
    config::Schema<G> s("landing gear");
    s.Number("drop", &G::drop, "m", "(0, 0.5]", "the feet's lowest point below the camera");
    s.Number("spread", &G::spread, "m", "(0, 1]", "|x| = |y| of each foot in B");
    s.Number("foot_radius", &G::foot_radius, "m", "(0, 0.05]", "radius of the spherical feet");
    s.Number("friction", &G::friction, "", "[0, 2]", "Coulomb friction coefficient of the feet");
    s.Number("restitution", &G::restitution, "", "[0, 1]", "restitution of the feet");
    s.Rule({"foot_radius"}, [](const G& g) {
      return g.foot_radius <= g.drop ? "" : "must not exceed drop (the feet hang below the camera)";
    });
    return s;
  }();
  return schema;
}

namespace {

// `camera_mount:`, a group of the vehicle's own members.
const config::Schema<VehicleParams>& CameraMountSchema() {
  using V = VehicleParams;
  static const config::Schema<V> schema = [] {
    config::Schema<V> s("camera mount");
    s.Vector("position", &V::p_B_C, "m", "[-2, 2]", "p_B_C: the camera centre in B").Required();
    s.Rule({"position"}, [](const V& v) {
      return v.p_B_C.z() < 0.0 ? "" : "z must be < 0: the camera sits below the CM";
    });
    return s;
  }();
  return schema;
}

}  // namespace

const config::Schema<VehicleParams>& VehicleParamsSchema() {
  using V = VehicleParams;
  static const config::Schema<V> schema = [] {
    config::Schema<V> s("vehicle");
    // Mass and inertia are required: a vehicle without them is not a vehicle, and a silent
    // default would hide a typo.
    s.Number("mass", &V::mass, "kg", "(0, 100]", "total mass").Required();
    s.Vector("inertia", &V::inertia, "kg m^2", "(0, 100]", "diagonal Ixx, Iyy, Izz in B")
        .Required();
    s.Section("rotors", &V::rotors, RotorParamsSchema()).Required();
    s.Number("linear_drag", &V::linear_drag, "N s/m", "[0, 100]",
             "c: drag force -c (v_G - wind_G)");
    s.Group("camera_mount", CameraMountSchema()).Required();
    s.Section("landing_gear", &V::gear, LandingGearParamsSchema());
    s.Section("shape", &V::shape, VehicleShapeParamsSchema());
    s.Section("autopilot", &V::autopilot, AutopilotParamsSchema()).Required();
    s.Section("imu", &V::imu, ImuParamsSchema()).Required();
    s.Section("barometer", &V::barometer, BarometerParamsSchema());
    s.Section("gnss", &V::gnss, GnssParamsSchema());
    return s;
  }();
  return schema;
}

VehicleParams ParseVehicle(config::Map& m) { return VehicleParamsSchema().Parse(m); }

VehicleParams LoadVehicle(const std::string& path) {
  config::Map m = config::LoadYamlFile(path);
  return ParseVehicle(m);
}

}  // namespace quadland::sim
