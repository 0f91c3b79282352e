#include "sim/dock.h"

#include <cmath>

namespace quadland::sim {
namespace {

using config::Schema;

const Schema<Sinusoids>& SinusoidsSchema(bool angle) {
  using S = Sinusoids;
  const auto make = [](const char* unit, const char* range) {
    Schema<S> s("sinusoids");
    s.Vector("amplitude", &S::amplitude, unit, range, "amplitude of each of the three terms");
    s.Vector("period", &S::period, "s", "[0.5, 1000]", "period of each term");
    s.Vector("phase", &S::phase, "rad", "[-pi, pi]", "phase of each term at t = 0");
    return s;
  };
  static const Schema<S> metres = make("m", "[0, 5]");
  static const Schema<S> radians = make("rad", "[0, 0.5]");
  return angle ? radians : metres;
}

const Schema<DockTravel>& TravelSchema(bool turning) {
  using T = DockTravel;
  const auto make = [](bool turn) {
    Schema<T> s(turn ? "dock circle" : "dock velocity");
    s.Number("speed", &T::speed, "m/s", "[0, 30]", "speed of the deck's origin");
    s.Number("heading", &T::heading, "rad", "[-pi, pi]", "direction of travel at t = 0, from X_G");
    if (turn) {
      s.Number("turn_rate", &T::turn_rate, "rad/s", "[-2, 2]",
               "yaw rate of the deck and its direction of travel");
    }
    return s;
  };
  static const Schema<T> straight = make(false);
  static const Schema<T> circle = make(true);
  return turning ? circle : straight;
}

const Schema<DockPath>& PathSchema() {
  using P = DockPath;
  static const Schema<P> schema = [] {
    Schema<P> s("dock path");
    s.List("x", &P::x, 1, 16, "m", "[-1000, 1000]", "waypoints' X in G (the first leg from 0)");
    s.List("y", &P::y, 1, 16, "m", "[-1000, 1000]", "waypoints' Y in G");
    s.List("speed", &P::speed, 1, 16, "m/s", "(0, 30]", "speed on the leg to each waypoint");
    s.Rule({"y"}, [](const P& p) {
      return p.y.size() == p.x.size() ? std::string() : std::string("must have as many as x");
    });
    s.Rule({"speed"}, [](const P& p) {
      return p.speed.size() == p.x.size() ? std::string() : std::string("must have as many as x");
    });
    return s;
  }();
  return schema;
}

const Schema<DockShip>& ShipSchema() {
  using S = DockShip;
  static const Schema<S> schema = [] {
    Schema<S> s("dock ship");
    s.Number("speed", &S::speed, "m/s", "[0, 30]", "drift speed");
    s.Number("heading", &S::heading, "rad", "[-pi, pi]", "drift direction, from X_G");
    s.Section("heave", &S::heave, SinusoidsSchema(false));
    s.Section("roll", &S::roll, SinusoidsSchema(true));
    s.Section("pitch", &S::pitch, SinusoidsSchema(true));
    return s;
  }();
  return schema;
}

const Schema<DockMotion>& MotionSchema() {
  using M = DockMotion;
  static const Schema<M> schema = [] {
    Schema<M> s("dock motion");
    s.Section("velocity", &M::velocity, TravelSchema(false)).Together(&M::has_velocity, 1);
    s.Section("circle", &M::circle, TravelSchema(true)).Together(&M::has_circle, 1);
    s.Section("path", &M::path, PathSchema()).Together(&M::has_path, 1);
    s.Section("ship", &M::ship, ShipSchema()).Together(&M::has_ship, 1);
    s.Rule({"circle", "path", "ship"}, [](const M& m) {
      const int n = int(m.has_velocity) + m.has_circle + m.has_path + m.has_ship;
      return n <= 1 ? std::string() : std::string("give one of velocity, circle, path, ship");
    });
    return s;
  }();
  return schema;
}

// The unicycle's displacement after t at speed v, initial heading h, turn rate w [m].
Eigen::Vector2d Unicycle(double v, double h, double w, double t) {
  if (std::abs(w) < 1e-9) return v * t * Eigen::Vector2d(std::cos(h), std::sin(h));
  const double r = v / w;
  return r * Eigen::Vector2d(std::sin(h + w * t) - std::sin(h), std::cos(h) - std::cos(h + w * t));
}

DeckState Travel(const DockTravel& d, double t) {
  DeckState s;
  const double yaw = d.turn_rate * t;
  const Eigen::Vector2d xy = Unicycle(d.speed, d.heading, d.turn_rate, t);
  s.T_G_D = MakePose(RotationFromEuler({0.0, 0.0, yaw}), Vec3(xy.x(), xy.y(), 0.0));
  s.v_G = d.speed * Vec3(std::cos(d.heading + yaw), std::sin(d.heading + yaw), 0.0);
  s.w_G = Vec3(0.0, 0.0, d.turn_rate);
  return s;
}

DeckState AlongPath(const DockPath& p, double t) {
  DeckState s;
  Vec3 from = Vec3::Zero();
  for (std::size_t i = 0; i < p.x.size(); ++i) {
    const Vec3 to(p.x[i], p.y[i], 0.0);
    const double length = (to - from).norm();
    const double duration = length / p.speed[i];
    if (t < duration) {
      const Vec3 dir = (to - from) / length;
      s.T_G_D.translation() = from + p.speed[i] * t * dir;
      s.v_G = p.speed[i] * dir;
      return s;
    }
    t -= duration;
    from = to;
  }
  s.T_G_D.translation() = from;
  return s;
}

DeckState Ship(const DockShip& d, double t) {
  DeckState s;
  const Vec3 drift = d.speed * Vec3(std::cos(d.heading), std::sin(d.heading), 0.0);
  const double roll = d.roll.Value(t), pitch = d.pitch.Value(t);
  s.T_G_D =
      MakePose(RotationFromEuler({roll, pitch, 0.0}), drift * t + Vec3(0.0, 0.0, d.heave.Value(t)));
  s.v_G = drift + Vec3(0.0, 0.0, d.heave.Rate(t));
  // R = Ry(pitch) Rx(roll): w = pitch' Y + Ry(pitch) roll' X.
  s.w_G = d.pitch.Rate(t) * Vec3::UnitY() +
          d.roll.Rate(t) * (Eigen::AngleAxisd(pitch, Vec3::UnitY()) * Vec3::UnitX());
  return s;
}

}  // namespace

double Sinusoids::Value(double t) const {
  double sum = 0.0;
  for (int i = 0; i < 3; ++i) sum += amplitude[i] * std::sin(2.0 * M_PI * t / period[i] + phase[i]);
  return sum;
}

double Sinusoids::Rate(double t) const {
  double sum = 0.0;
  for (int i = 0; i < 3; ++i) {
    const double w = 2.0 * M_PI / period[i];
    sum += amplitude[i] * w * std::cos(w * t + phase[i]);
  }
  return sum;
}

DockMotionKind DockMotion::kind() const {
  if (has_velocity) return DockMotionKind::kVelocity;
  if (has_circle) return DockMotionKind::kCircle;
  if (has_path) return DockMotionKind::kPath;
  if (has_ship) return DockMotionKind::kShip;
  return DockMotionKind::kStatic;
}

const Schema<DockParams>& DockParamsSchema() {
  using D = DockParams;
  static const Schema<D> schema = [] {
    Schema<D> s("dock params");
    s.Tuple("size", {&D::size_x, &D::size_y, &D::height}, "m", "[0.01, 100]",
            "extent along X_D, Y_D and the height (the ground plane is at z = -height in G)");
    s.Tuple("centre", {&D::centre_x, &D::centre_y}, "m", "[-100, 100]",
            "centre of the top face in D (the board's reference point is D's origin)");
    s.Number("friction", &D::friction, "-", "[0, 2]", "Coulomb friction of dock and ground");
    s.Section("motion", &D::motion, MotionSchema());
    return s;
  }();
  return schema;
}

DockParams ParseDockParams(config::Map& m) { return DockParamsSchema().Parse(m); }

DeckState DeckAt(const DockMotion& m, double t) {
  switch (m.kind()) {
    case DockMotionKind::kVelocity:
      return Travel(m.velocity, t);
    case DockMotionKind::kCircle:
      return Travel(m.circle, t);
    case DockMotionKind::kPath:
      return AlongPath(m.path, t);
    case DockMotionKind::kShip:
      return Ship(m.ship, t);
    case DockMotionKind::kStatic:
      break;
  }
  return DeckState{};
}

}  // namespace quadland::sim
