// Building blocks of the procedural textures: value noise, box-filtered stripes and colour
// helpers. Every function is a pure function of its arguments (no state), so a pixel's colour
// does not depend on which thread renders it.
//
// Anti-aliasing: a texture is looked up with the footprint w of the sample on the surface
// (metres). Stripes are box-filtered exactly over that footprint; noise octaves and per-cell
// colour variations finer than the footprint fade to their mean.
#ifndef KESTREL_TOOLS_SYNTH_PATTERN_H_
#define KESTREL_TOOLS_SYNTH_PATTERN_H_

#include <Eigen/Core>
#include <cstdint>

namespace kestrel::synth {

inline float Saturate(float x) { return x < 0.0f ? 0.0f : (x > 1.0f ? 1.0f : x); }
inline float SmoothStep(float edge0, float edge1, float x) {
  const float t = Saturate((x - edge0) / (edge1 - edge0));
  return t * t * (3.0f - 2.0f * t);
}
inline Eigen::Vector3f Mix(const Eigen::Vector3f& a, const Eigen::Vector3f& b, float t) { return a + (b - a) * t; }

// Value noise in [0, 1]: random values on the integer lattice, interpolated with smoothstep.
float ValueNoise(float x, float y, uint32_t seed);
// Fractal sum of `octaves` value-noise octaves (each twice the frequency, half the amplitude)
// with base period `period` metres, in [0, 1]. Octaves whose period is below the footprint
// are replaced by their mean 0.5.
float Fbm(float x, float y, float period, int octaves, float footprint, uint32_t seed);

// The share of [x - w/2, x + w/2] covered by a periodic pulse that is on for the first `duty`
// of each period: the box filter of the square wave, exact. With F(x) = floor(x) duty +
// min(fract(x), duty) (coverage of [0, x], x in periods) it is (F(x + w/2) - F(x - w/2)) / w.
float FilteredPulse(float x, float period, float duty, float footprint);

// The share of [x - w/2, x + w/2] inside the band |x| <= half_width: a painted line of width
// 2 half_width seen through a footprint w, box-filtered exactly.
float BandCoverage(float x, float half_width, float footprint);

// How much of a detail of size `feature` survives at footprint `footprint`: 1 when the feature
// spans four footprints or more, 0 when it is smaller than one.
float DetailVisibility(float feature, float footprint);

// Colours are chosen in sRGB (what a designer picks) and rendered in linear light.
Eigen::Vector3f SrgbToLinear(const Eigen::Vector3f& srgb);
// h in turns [0, 1), s and v in [0, 1]; sRGB result.
Eigen::Vector3f HsvToSrgb(float h, float s, float v);

}  // namespace kestrel::synth

#endif  // KESTREL_TOOLS_SYNTH_PATTERN_H_
