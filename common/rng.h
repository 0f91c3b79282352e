// Seeded random streams (SPEC §4: same scene + seed => bit-identical results).
//
// Every random source (autopilot noise, IMU, wind, camera noise, frame drops, scene sampling)
// draws from its own Rng, made from (trial seed, stream id). Streams are independent of each
// other and of the order in which they are created, so adding a source never changes another's
// numbers, and no global state or thread count enters. Normal deviates use our own Box–Muller
// so results do not depend on the standard library's distribution code.
#pragma once

#include <cmath>
#include <cstdint>
#include <random>

namespace quadland {

// Stream ids: one per random source. Append only; never renumber.
enum class Stream : std::uint64_t {
  kScene = 1,
  kAutopilot = 2,
  kImu = 3,
  kWind = 4,
  kCamera = 5,
  kFrameDrop = 6,
  kMotor = 7,
  kEstimator = 8,
  kBarometer = 9,
  kNavigation = 10,
  kBoardPlacement = 11,
  kGnss = 12,
  kClutter = 13,
  kOccluders = 14,
};

// SplitMix64 finaliser: a bijective 64-bit mix.
constexpr std::uint64_t Mix64(std::uint64_t x) {
  x += 0x9E3779B97F4A7C15ull;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
  return x ^ (x >> 31);
}

// Seed for trial `index` of a sweep with base seed `base`.
constexpr std::uint64_t TrialSeed(std::uint64_t base, std::uint64_t index) {
  return Mix64(Mix64(base) ^ Mix64(index + 0x5851F42D4C957F2Dull));
}

class Rng {
 public:
  Rng(std::uint64_t seed, Stream stream)
      : engine_(Mix64(seed ^ Mix64(static_cast<std::uint64_t>(stream) * 0xD1B54A32D192ED03ull))) {}

  // Uniform in [0, 1).
  double Uniform() { return static_cast<double>(engine_() >> 11) * 0x1.0p-53; }
  // Uniform in [lo, hi).
  double Uniform(double lo, double hi) { return lo + (hi - lo) * Uniform(); }
  // Standard normal (Box–Muller, both deviates used).
  double Normal() {
    if (has_spare_) {
      has_spare_ = false;
      return spare_;
    }
    double u1 = Uniform();
    while (u1 <= 0.0) u1 = Uniform();
    const double u2 = Uniform();
    const double r = std::sqrt(-2.0 * std::log(u1));
    spare_ = r * std::sin(2.0 * M_PI * u2);
    has_spare_ = true;
    return r * std::cos(2.0 * M_PI * u2);
  }
  double Normal(double mean, double sigma) { return mean + sigma * Normal(); }
  bool Bernoulli(double p) { return Uniform() < p; }
  std::uint64_t Next() { return engine_(); }

 private:
  std::mt19937_64 engine_;
  bool has_spare_ = false;
  double spare_ = 0.0;
};

}  // namespace quadland
