// A small, fully specified random stream: SplitMix64 (Steele, Lea & Flood
// 2014). Each run derives its own stream from (seed, run index) by hashing,
// so run i never depends on how many numbers other runs drew, on thread
// count, shard or resume. The conversion to [0, 1) is written out here
// (53 high bits) so results do not depend on a standard library's
// distribution implementation.
//
// Public because it defines the reproducibility contract that sampling.hpp
// and docs/INTERFACE.md 3.5 state (Scenario::stream_seed is such a seed).
// The free functions are pure; a Stream is a plain value: one per thread (or
// per run), never shared.
#pragma once

#include <cmath>
#include <cstdint>

namespace slipbench {

/// One SplitMix64 mixing step: a bijective hash of 64-bit words.
inline std::uint64_t splitmix64(std::uint64_t x) {
  x += 0x9E3779B97F4A7C15ULL;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ULL;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBULL;
  return x ^ (x >> 31);
}

/// Seed of run `index`'s own stream in a study with `seed`, for purpose
/// `salt` (e.g. sampling vs. path generation).
inline std::uint64_t stream_seed(std::uint64_t seed, std::uint64_t index, std::uint64_t salt = 0) {
  return splitmix64(splitmix64(splitmix64(seed) ^ index) ^ (salt * 0xD1B54A32D192ED03ULL));
}

/// A SplitMix64 stream: the same numbers on every machine and compiler.
class Stream {
 public:
  explicit Stream(std::uint64_t seed) : state_(seed) {}
  std::uint64_t next() {
    state_ += 0x9E3779B97F4A7C15ULL;
    std::uint64_t z = state_;
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
    return z ^ (z >> 31);
  }
  /// Uniform on [0, 1).
  double uniform() { return static_cast<double>(next() >> 11) * 0x1.0p-53; }
  /// Uniform on [a, b).
  double uniform(double a, double b) { return a + (b - a) * uniform(); }
  /// Two independent standard normals (Box–Muller, written out so that
  /// they do not depend on a standard library's distribution): subset
  /// simulation's points and the sensor noise of docs/MODEL.md 6c.
  void normal_pair(double& a, double& b) {
    double u1 = uniform();
    while (u1 <= 0) u1 = uniform();
    const double u2 = uniform();
    const double r = std::sqrt(-2.0 * std::log(u1));
    a = r * std::cos(2.0 * 3.14159265358979323846 * u2);
    b = r * std::sin(2.0 * 3.14159265358979323846 * u2);
  }

 private:
  std::uint64_t state_;
};

}  // namespace slipbench
