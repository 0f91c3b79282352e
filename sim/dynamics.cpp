#include "sim/dynamics.h"

#include <btBulletDynamicsCommon.h>

#include <cmath>
#include <stdexcept>

namespace quadland::sim {
namespace {

btVector3 ToBt(const Vec3& v) { return btVector3(v.x(), v.y(), v.z()); }
Vec3 FromBt(const btVector3& v) { return Vec3(v.x(), v.y(), v.z()); }

// Thin plate standing for the frame: only touches anything when the vehicle is tipped over.
constexpr double kPlateHalfHeight = 0.015;  // [m]
constexpr double kPlateMargin = 0.005;      // [m] Bullet collision margin of the plate
// A manifold point closer than this counts as contact [m] (Bullet keeps points up to its
// breaking threshold, which is larger).
constexpr double kContactDistance = 1e-3;

// A moving dock's body and its velocity over the coming step (Bullet's pre-tick callback data).
struct DockDrive {
  btRigidBody* dock = nullptr;
  btVector3 v_G{0, 0, 0}, w_G{0, 0, 0};
};

}  // namespace

struct VehicleSim::Bullet {
  btDefaultCollisionConfiguration config;
  btCollisionDispatcher dispatcher{&config};
  btDbvtBroadphase broadphase;
  btSequentialImpulseConstraintSolver solver;
  btDiscreteDynamicsWorld world{&dispatcher, &broadphase, &solver, &config};

  btCompoundShape vehicle_shape{false};
  std::unique_ptr<btBoxShape> plate;
  std::unique_ptr<btSphereShape> foot;
  std::unique_ptr<btRigidBody> body;

  std::unique_ptr<btBoxShape> dock_shape;
  std::unique_ptr<btStaticPlaneShape> ground_shape;
  std::unique_ptr<btRigidBody> dock;
  std::unique_ptr<btRigidBody> ground;
  DockDrive drive;  // a moving dock's velocity

  ~Bullet() {
    if (body) world.removeRigidBody(body.get());
    if (dock) world.removeRigidBody(dock.get());
    if (ground) world.removeRigidBody(ground.get());
  }
};

namespace {

// Bullet's pre-tick callback: a kinematic body's velocity is the one the dock's motion gives.
// Bullet derives it from the last two poses, in single precision, where a rotation of 1e-4 rad
// per step rounds to none (acos of a quaternion's w = 1 - 5e-9), so a turning deck would not
// turn what rests on it.
void SetDockVelocity(btDynamicsWorld* world, btScalar /*dt*/) {
  const auto* d = static_cast<const DockDrive*>(world->getWorldUserInfo());
  d->dock->setLinearVelocity(d->v_G);
  d->dock->setAngularVelocity(d->w_G);
}

}  // namespace

VehicleSim::VehicleSim(const VehicleParams& vehicle, const WorldParams& world)
    : vehicle_(vehicle), world_(world), bt_(std::make_unique<Bullet>()) {
  VehicleParamsSchema().Validate(vehicle);
  Bullet& b = *bt_;
  b.world.setGravity(btVector3(0, 0, -world.gravity));
  // Two friction directions at every contact. Bullet's default uses one only when the sliding
  // speed is tiny (|v_t|^2 < SIMD_EPSILON), so a resting vehicle slid freely along the other
  // axis (measured: 0.2 mm/s creep decaying only by the drag).
  b.world.getSolverInfo().m_solverMode |= SOLVER_USE_2_FRICTION_DIRECTIONS;

  // Vehicle: a compound of the plate and four feet, its local frame B (CM at the origin). The
  // mass properties are set explicitly from the asset, not computed from the shapes.
  const LandingGearParams& g = vehicle.gear;
  b.plate = std::make_unique<btBoxShape>(btVector3(g.spread, g.spread, kPlateHalfHeight));
  b.plate->setMargin(kPlateMargin);
  b.vehicle_shape.addChildShape(btTransform::getIdentity(), b.plate.get());
  b.foot = std::make_unique<btSphereShape>(g.foot_radius);
  const double z_foot = GearBottomZ(vehicle) + g.foot_radius;  // sphere centre in B
  for (int i = 0; i < 4; ++i) {
    const double sx = (i & 1) ? 1.0 : -1.0, sy = (i & 2) ? 1.0 : -1.0;
    btTransform t = btTransform::getIdentity();
    t.setOrigin(btVector3(sx * g.spread, sy * g.spread, z_foot));
    b.vehicle_shape.addChildShape(t, b.foot.get());
  }
  btRigidBody::btRigidBodyConstructionInfo info(vehicle.mass, nullptr, &b.vehicle_shape,
                                                ToBt(vehicle.inertia));
  info.m_linearDamping = 0;  // drag is an explicit force
  info.m_angularDamping = 0;
  info.m_friction = g.friction;
  info.m_restitution = g.restitution;
  b.body = std::make_unique<btRigidBody>(info);
  b.body->setActivationState(DISABLE_DEACTIVATION);
  b.body->setSleepingThresholds(0, 0);
  // The gyroscopic term -w x (I w) of Eq. 2.20d, integrated implicitly in the body frame.
  b.body->setFlags(BT_ENABLE_GYROSCOPIC_FORCE_IMPLICIT_BODY);
  b.world.addRigidBody(b.body.get());

  if (world.contact) {
    const DockParams& d = world.dock;
    b.dock_shape =
        std::make_unique<btBoxShape>(btVector3(d.size_x / 2.0, d.size_y / 2.0, d.height / 2.0));
    btTransform t = btTransform::getIdentity();
    t.setOrigin(btVector3(d.centre_x, d.centre_y, -d.height / 2.0));
    btRigidBody::btRigidBodyConstructionInfo di(0.0, nullptr, b.dock_shape.get());
    di.m_startWorldTransform = t;
    di.m_friction = d.friction;
    b.dock = std::make_unique<btRigidBody>(di);
    if (d.motion.moving()) {
      b.dock->setCollisionFlags(b.dock->getCollisionFlags() |
                                btCollisionObject::CF_KINEMATIC_OBJECT);
      b.dock->setActivationState(DISABLE_DEACTIVATION);
      b.drive.dock = b.dock.get();
      b.world.setInternalTickCallback(&SetDockVelocity, &b.drive, true);
    }
    b.world.addRigidBody(b.dock.get());

    b.ground_shape = std::make_unique<btStaticPlaneShape>(btVector3(0, 0, 1), -d.height);
    btRigidBody::btRigidBodyConstructionInfo gi(0.0, nullptr, b.ground_shape.get());
    gi.m_friction = d.friction;
    b.ground = std::make_unique<btRigidBody>(gi);
    b.world.addRigidBody(b.ground.get());
  }
  SetState(InitialState{});
}

VehicleSim::~VehicleSim() = default;

void VehicleSim::SetState(const InitialState& s) {
  btRigidBody& body = *bt_->body;
  const Quat q(s.R_G_B);
  btTransform t(btQuaternion(q.x(), q.y(), q.z(), q.w()), ToBt(s.p_G_B));
  body.setWorldTransform(t);
  body.setInterpolationWorldTransform(t);
  body.setLinearVelocity(ToBt(s.v_G));
  body.setAngularVelocity(ToBt(s.R_G_B * s.w_B));
  body.setInterpolationLinearVelocity(ToBt(s.v_G));
  body.setInterpolationAngularVelocity(ToBt(s.R_G_B * s.w_B));
  body.clearForces();
  body.updateInertiaTensor();
  // Forget contact points of a previous placement.
  if (body.getBroadphaseHandle()) {
    bt_->world.getBroadphase()->getOverlappingPairCache()->cleanProxyFromPairs(
        body.getBroadphaseHandle(), &bt_->dispatcher);
  }
  state_ = VehicleState{};
  PlaceDock(0.0, 0.0);
  state_.omega = s.omega;
  state_.U = Unmix(vehicle_.rotors, s.omega);
  ReadBack(0.0, s.v_G);
}

void VehicleSim::Step(double dt, const RotorSpeeds& omega_cmd, const Vec3& f_ext_G) {
  if (!(dt > 0.0)) throw std::invalid_argument("VehicleSim::Step: dt must be > 0");
  const RotorParams& r = vehicle_.rotors;
  const double tau = r.motor_time_constant;
  // Exact discretisation of tau dOmega/dt = cmd - Omega with cmd held over the step.
  const double k = tau > 0.0 ? -std::expm1(-dt / tau) : 1.0;
  bool saturated = false;
  for (int i = 0; i < 4; ++i) {
    double c = omega_cmd[i];
    if (!(c >= r.omega_min)) {  // also catches NaN
      c = r.omega_min;
      saturated = true;
    } else if (c > r.omega_max) {
      c = r.omega_max;
      saturated = true;
    }
    state_.omega[i] += k * (c - state_.omega[i]);
  }
  Advance(dt, Unmix(r, state_.omega), f_ext_G);
  state_.saturated = saturated;
}

void VehicleSim::StepInputs(double dt, const Inputs& U, const Vec3& f_ext_G) {
  if (!(dt > 0.0)) throw std::invalid_argument("VehicleSim::StepInputs: dt must be > 0");
  const MixResult mix = Mix(vehicle_.rotors, U);
  state_.omega = mix.omega;
  Advance(dt, U, f_ext_G);
  state_.saturated = mix.saturated;
}

void VehicleSim::Advance(double dt, const Inputs& U, const Vec3& f_ext_G) {
  btRigidBody& body = *bt_->body;
  const Vec3 v_before_G = FromBt(body.getLinearVelocity());
  const btMatrix3x3& R = body.getWorldTransform().getBasis();
  // Eq. 2.19: thrust along +Z_B and torques in B, rotated into G for Bullet; drag on v_G.
  const btVector3 thrust_G = R * btVector3(0, 0, U[0]);
  const btVector3 torque_G = R * btVector3(U[1], U[2], U[3]);
  const btVector3 drag_G = -vehicle_.linear_drag * body.getLinearVelocity();
  body.applyCentralForce(thrust_G + drag_G + ToBt(f_ext_G));
  body.applyTorque(torque_G);
  PlaceDock(state_.t, dt);
  // One step of exactly dt: maxSubSteps = 0 makes Bullet step by dt without its fixed-step
  // accumulator or interpolation. Gravity is added by the world; forces are cleared after.
  bt_->world.stepSimulation(dt, 0);
  state_.U = U;
  ReadBack(dt, v_before_G);
}

void VehicleSim::PlaceDock(double t, double dt) {
  const DockMotion& motion = world_.dock.motion;
  if (!motion.moving() || !bt_->dock) return;
  const DockParams& d = world_.dock;
  const Eigen::Translation3d p_D_box(d.centre_x, d.centre_y, -d.height / 2.0);
  // Bullet finds the contacts at the step's start, where the vehicle is, so the dock is placed
  // there too (placed where the step ends, a deck turning at w would creep its load at w times
  // the distance it moves in a step, 0.2 mm/s at 0.2 rad/s and 1 m/s), and given its velocity
  // at mid-step, the mean over the step to second order.
  const DeckState start = DeckAt(motion, t);
  const Pose T_G_box = start.T_G_D * p_D_box;
  const Quat q(T_G_box.linear());
  bt_->dock->setWorldTransform(
      btTransform(btQuaternion(q.x(), q.y(), q.z(), q.w()), ToBt(T_G_box.translation())));
  const DeckState mid = DeckAt(motion, t + 0.5 * dt);
  bt_->drive.v_G = ToBt(mid.PointVelocity((mid.T_G_D * p_D_box).translation()));
  bt_->drive.w_G = ToBt(mid.w_G);
  deck_ = dt > 0.0 ? DeckAt(motion, t + dt) : start;
}

void VehicleSim::ReadBack(double dt, const Vec3& v_before_G) {
  const btRigidBody& body = *bt_->body;
  const btTransform& t = body.getWorldTransform();
  const btQuaternion q = t.getRotation();
  state_.q_G_B = Quat(q.w(), q.x(), q.y(), q.z()).normalized();
  state_.R_G_B = state_.q_G_B.toRotationMatrix();
  state_.p_G_B = FromBt(t.getOrigin());
  state_.v_G = FromBt(body.getLinearVelocity());
  state_.w_B = state_.R_G_B.transpose() * FromBt(body.getAngularVelocity());
  const Vec3 g_G(0, 0, -world_.gravity);
  if (dt > 0.0) {
    state_.t += dt;
    state_.f_B = state_.R_G_B.transpose() * ((state_.v_G - v_before_G) / dt - g_G);
  } else {
    state_.f_B = Vec3::Zero();  // unknown before the first step
  }
  bool contact = false;
  btDispatcher* d = bt_->world.getDispatcher();
  for (int i = 0; i < d->getNumManifolds() && !contact; ++i) {
    const btPersistentManifold* m = d->getManifoldByIndexInternal(i);
    if (m->getBody0() != &body && m->getBody1() != &body) continue;
    for (int j = 0; j < m->getNumContacts(); ++j) {
      if (m->getContactPoint(j).getDistance() < kContactDistance) {
        contact = true;
        break;
      }
    }
  }
  state_.in_contact = contact;
}

}  // namespace quadland::sim
