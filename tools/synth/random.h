// Deterministic random numbers for scene and flight generation.
//
// "Same seed, same bytes" needs numbers that do not depend on the standard library: the engine
// std::mt19937_64 is specified bit for bit by the standard, but std::uniform_real_distribution
// and std::normal_distribution are not (libstdc++ and libc++ differ), so the mapping from engine
// bits to numbers is done here.
#ifndef KESTREL_TOOLS_SYNTH_RANDOM_H_
#define KESTREL_TOOLS_SYNTH_RANDOM_H_

#include <cstdint>
#include <random>

namespace kestrel::synth {

class Random {
 public:
  explicit Random(uint64_t seed);

  // An independent generator for one named part of the generation (the city, one flight, ...),
  // so that changing how much one part draws does not change the others.
  Random Fork(uint64_t stream) const;

  uint64_t Bits();
  double Uniform(double lo, double hi);  // [lo, hi)
  int UniformInt(int lo, int hi);        // [lo, hi], inclusive
  bool Chance(double probability);
  double Normal(double mean, double stddev);  // Box-Muller

 private:
  uint64_t seed_;
  std::mt19937_64 engine_;
};

// 32-bit integer hashes for procedural textures: the same inputs give the same value anywhere.
uint32_t Hash(uint32_t a);
uint32_t Hash(uint32_t a, uint32_t b);
uint32_t Hash(uint32_t a, uint32_t b, uint32_t c);
// Maps a hash to [0, 1).
inline float HashToUnit(uint32_t h) { return static_cast<float>(h >> 8) * (1.0f / 16777216.0f); }

}  // namespace kestrel::synth

#endif  // KESTREL_TOOLS_SYNTH_RANDOM_H_
