#pragma once
/// @file random.hpp
/// The one random generator of the library: SplitMix64, fully specified here, so the same seed
/// gives the same numbers on every platform and standard library. A generator is a value: each
/// parallel work item makes its own from a seed derived from its index (never a shared one).
#include <cstdint>

namespace slampost {

/// SplitMix64's output function: a bijective 64-bit mix. `mix64(seed + k * 0x9E3779B97F4A7C15)`
/// is the k-th draw of Rng(seed), so it also serves as a stateless hash of an index.
constexpr std::uint64_t mix64(std::uint64_t z) {
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}

/// A small counter-based generator (SplitMix64) with uniform and normal draws.
class Rng {
 public:
  static constexpr std::uint64_t kGolden = 0x9E3779B97F4A7C15ull;
  explicit Rng(std::uint64_t seed) : s_(seed) {}
  std::uint64_t next() { return mix64(s_ += kGolden); }
  /// Uniform in [0, 1).
  double uniform() { return static_cast<double>(next() >> 11) * 0x1.0p-53; }
  /// Standard normal (Box-Muller, one value per call).
  double normal();

 private:
  std::uint64_t s_;
};

}  // namespace slampost
