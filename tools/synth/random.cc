#include "tools/synth/random.h"

#include <cmath>

namespace kestrel::synth {

Random::Random(uint64_t seed) : seed_(seed), engine_(seed) {}

Random Random::Fork(uint64_t stream) const {
  // SplitMix64's finaliser spreads (seed, stream) over the whole seed space.
  uint64_t z = seed_ + 0x9E3779B97F4A7C15ull * (stream + 1);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return Random(z ^ (z >> 31));
}

uint64_t Random::Bits() { return engine_(); }

double Random::Uniform(double lo, double hi) {
  const double unit = static_cast<double>(Bits() >> 11) * 0x1.0p-53;  // 53 random mantissa bits
  return lo + (hi - lo) * unit;
}

int Random::UniformInt(int lo, int hi) {
  const uint64_t range = static_cast<uint64_t>(static_cast<int64_t>(hi) - lo + 1);
  // Multiply-shift maps 64 random bits onto [0, range) with negligible bias for small ranges.
  const auto offset = static_cast<uint64_t>((static_cast<unsigned __int128>(Bits()) * range) >> 64);
  return static_cast<int>(lo + static_cast<int64_t>(offset));
}

bool Random::Chance(double probability) { return Uniform(0.0, 1.0) < probability; }

double Random::Normal(double mean, double stddev) {
  const double u1 = 1.0 - Uniform(0.0, 1.0);  // (0, 1]: log is finite
  const double u2 = Uniform(0.0, 1.0);
  return mean + stddev * std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * M_PI * u2);
}

uint32_t Hash(uint32_t a) {
  // An avalanching integer mix (xor-shift-multiply rounds).
  a ^= a >> 16;
  a *= 0x7FEB352Du;
  a ^= a >> 15;
  a *= 0x846CA68Bu;
  a ^= a >> 16;
  return a;
}

uint32_t Hash(uint32_t a, uint32_t b) { return Hash(a ^ Hash(b + 0x9E3779B9u)); }

uint32_t Hash(uint32_t a, uint32_t b, uint32_t c) { return Hash(a ^ Hash(b ^ Hash(c + 0x85EBCA6Bu))); }

}  // namespace kestrel::synth
