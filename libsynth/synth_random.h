// Counter-based random numbers for the dataset generator.
//
// Every random choice of the photos, cameras and point cloud is drawn from a
// hash of (seed, purpose, a, b) (a = image index, b = pixel index, ...), never
// from a generator shared across threads, so a value does not depend on the
// order in which threads reach it: the same seed gives byte-identical files
// whatever the thread count. The hash is SplitMix64's finalizer (Steele,
// Lea & Flood, "Fast splittable pseudorandom number generators", OOPSLA
// 2014), applied to the running state after each input word.
#pragma once

#include <cmath>
#include <cstdint>
#include <numbers>

namespace meshloc::synth {

// What a random stream is for; distinct purposes give independent streams
// for the same (a, b).
enum class RandomPurpose : uint64_t {
  kDbCamera = 1,
  kQueryCamera = 2,
  kQueryIntrinsics = 3,
  kExposure = 4,
  kSensorNoise = 5,
  kCloudThinning = 6,
  kCloudNoise = 7,
  kCloudOutlier = 8,
  kCloudBlob = 9,
  kSun = 10,
};

inline uint64_t SplitMix64(uint64_t x) {
  x += 0x9E3779B97F4A7C15ull;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
  return x ^ (x >> 31);
}

inline uint64_t HashCounter(uint64_t seed, RandomPurpose purpose, uint64_t a, uint64_t b = 0) {
  uint64_t h = SplitMix64(seed);
  h = SplitMix64(h ^ static_cast<uint64_t>(purpose));
  h = SplitMix64(h ^ a);
  return SplitMix64(h ^ b);
}

// A small stream of numbers from one counter key: state advances by
// SplitMix64's golden-ratio increment, each output is the finalized state.
class CounterRng {
 public:
  CounterRng(uint64_t seed, RandomPurpose purpose, uint64_t a, uint64_t b = 0)
      : state_(HashCounter(seed, purpose, a, b)) {}

  uint64_t NextU64() {
    state_ += 0x9E3779B97F4A7C15ull;
    return SplitMix64(state_);
  }
  // Uniform in [0, 1) with 53 random bits.
  double Uniform() { return static_cast<double>(NextU64() >> 11) * 0x1.0p-53; }
  double Uniform(double lo, double hi) { return lo + (hi - lo) * Uniform(); }
  // Uniform integer in [0, n); n > 0.
  uint64_t Index(uint64_t n) { return static_cast<uint64_t>(Uniform() * static_cast<double>(n)) % n; }
  // Standard normal (Box-Muller; the second value of each pair is discarded
  // so that every call consumes exactly two words).
  double Normal() {
    const double u1 = 1.0 - Uniform();  // (0, 1]: log is finite
    const double u2 = Uniform();
    return std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * std::numbers::pi * u2);
  }

 private:
  uint64_t state_;
};

}  // namespace meshloc::synth
