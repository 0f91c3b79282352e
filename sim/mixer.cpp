#include "sim/mixer.h"

#include <algorithm>
#include <cmath>

namespace quadland::sim {

MixResult Mix(const RotorParams& p, const Inputs& U) {
  const double a = U[0] / (4.0 * p.b);
  const double r = U[1] / (2.0 * p.b * p.l);
  const double q = U[2] / (2.0 * p.b * p.l);
  const double y = U[3] / (4.0 * p.d);
  const std::array<double, 4> w2 = {a - q - y, a - r + y, a + q - y, a + r + y};
  const double lo = p.omega_min * p.omega_min;
  const double hi = p.omega_max * p.omega_max;
  MixResult out;
  for (int i = 0; i < 4; ++i) {
    // Comparisons rather than clamp so that a NaN input is reported as saturated, not passed on.
    double w = w2[i];
    if (!(w >= lo)) {
      w = lo;
      out.saturated = true;
    } else if (w > hi) {
      w = hi;
      out.saturated = true;
    }
    out.omega[i] = std::sqrt(w);
  }
  return out;
}

Inputs Unmix(const RotorParams& p, const RotorSpeeds& omega) {
  std::array<double, 4> w;
  for (int i = 0; i < 4; ++i) w[i] = omega[i] * omega[i];
  return {p.b * (w[0] + w[1] + w[2] + w[3]), p.b * p.l * (w[3] - w[1]), p.b * p.l * (w[2] - w[0]),
          p.d * (w[1] + w[3] - w[0] - w[2])};
}

}  // namespace quadland::sim
