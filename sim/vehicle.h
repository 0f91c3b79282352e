// The vehicle asset (SPEC §3.3, assets/vehicles/*.yaml): mass properties, rotors, motors, drag,
// camera mount, landing gear, and the autopilot and IMU sections.
//
// Frames: B is FLU with its origin at the centre of mass (SPEC §2). The camera looks straight
// down (R_B_C = DownwardCameraRotation()) from p_B_C, below the CM; the landing gear's feet reach
// gear.drop below the camera (thesis 3.5.1: 8 cm).
//
// Read strictly through VehicleParamsSchema; a bad asset is a config::ConfigError naming file,
// line and key (exit 2 at the command line).
#pragma once

#include <string>
#include <vector>

#include "common/config.h"
#include "common/geometry.h"
#include "common/schema.h"
#include "sim/autopilot.h"
#include "sim/barometer.h"
#include "sim/gnss.h"
#include "sim/imu.h"
#include "sim/mixer.h"

namespace quadland::sim {

// Landing gear: four spherical feet on the diagonals between the arms, centred at
// (±spread, ±spread, p_B_C.z - drop + foot_radius) in B, so that their lowest point is `drop`
// below the camera.
struct LandingGearParams {
  double drop = 0.08;         // [m] feet's lowest point below the camera
  double spread = 0.12;       // [m] |x|=|y| of each foot in B
  double foot_radius = 0.01;  // [m] radius of the spherical feet
  double friction = 0.9;      // [-] Coulomb friction coefficient of the feet
  double restitution = 0.0;   // [-] restitution of the feet
};

// The vehicle's outline for its shadow (sim/renderer.h ShadowCaster), in B: a body box centred
// on the CM, four arms from the CM to the rotor axes (rotors.arm_length along +X_B, -Y_B, -X_B,
// +Y_B: rotor 1 front, 2 right, 3 rear, 4 left) and a rotor disk on each.
struct VehicleShapeParams {
  Vec3 body = Vec3(0.14, 0.14, 0.06);  // [m] body box extent along X_B, Y_B, Z_B
  double arm_width = 0.02;             // [m]
  double rotor_radius = 0.1;           // [m] rotor disk radius
  double rotor_height = 0.03;          // [m] the disks' height above the CM
};

const config::Schema<VehicleShapeParams>& VehicleShapeParamsSchema();

// Ranges, units and docs: VehicleParamsSchema (vehicle.cpp, docs/config-keys.md).
struct VehicleParams {
  double mass = 1.0;                           // [kg]
  Vec3 inertia = Vec3(0.0105, 0.0105, 0.019);  // [kg m^2] diagonal in B
  RotorParams rotors;                          // sim/mixer.h (Eq. 2.11) and the motor lag
  double linear_drag = 0.1;                    // [N s/m]
  Vec3 p_B_C = Vec3(0.0, 0.0, -0.05);          // [m] camera position in B; z < 0
  CameraMount camera_mount() const { return DownwardMount(p_B_C); }
  LandingGearParams gear;
  VehicleShapeParams shape;   // `shape:`, for the shadow
  AutopilotParams autopilot;  // sim/autopilot.h
  ImuParams imu;              // sim/imu.h
  BarometerParams barometer;  // sim/barometer.h: the autopilot's altitude and climb
  GnssParams gnss;            // sim/gnss.h: its horizontal position and velocity
};

// The vehicle file's tables: `rotors:`, `landing_gear:` and the whole file.
const config::Schema<RotorParams>& RotorParamsSchema();
const config::Schema<LandingGearParams>& LandingGearParamsSchema();
const config::Schema<VehicleParams>& VehicleParamsSchema();

// The lowest point of the landing gear in B [m] (negative): p_B_C.z - gear.drop.
double GearBottomZ(const VehicleParams& v);

// The shadow's convex polygons in B: the body box's six faces, one strip per arm (at the CM's
// height) and a 24-gon per rotor disk.
std::vector<std::vector<Vec3>> VehicleSilhouette(const VehicleParams& v);

// Reads a vehicle mapping (the whole asset file, already opened). Rejects unknown keys.
VehicleParams ParseVehicle(config::Map& m);

// Loads and validates an asset file. Throws config::ConfigError.
VehicleParams LoadVehicle(const std::string& path);

}  // namespace quadland::sim
