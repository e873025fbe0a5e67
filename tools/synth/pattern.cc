#include "tools/synth/pattern.h"

#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>

#include "tools/synth/random.h"

namespace kestrel::synth {

float ValueNoise(float x, float y, uint32_t seed) {
  const float fx = std::floor(x);
  const float fy = std::floor(y);
  const auto ix = static_cast<uint32_t>(static_cast<int32_t>(fx));
  const auto iy = static_cast<uint32_t>(static_cast<int32_t>(fy));
  const float tx = x - fx;
  const float ty = y - fy;
  const float sx = tx * tx * (3.0f - 2.0f * tx);
  const float sy = ty * ty * (3.0f - 2.0f * ty);
  const float v00 = HashToUnit(Hash(ix, iy, seed));
  const float v10 = HashToUnit(Hash(ix + 1, iy, seed));
  const float v01 = HashToUnit(Hash(ix, iy + 1, seed));
  const float v11 = HashToUnit(Hash(ix + 1, iy + 1, seed));
  const float a = v00 + (v10 - v00) * sx;
  const float b = v01 + (v11 - v01) * sx;
  return a + (b - a) * sy;
}

float Fbm(float x, float y, float period, int octaves, float footprint, uint32_t seed) {
  float sum = 0.0f;
  float amplitude = 0.5f;
  float total = 0.0f;
  for (int i = 0; i < octaves; ++i) {
    const float visible = DetailVisibility(period, footprint);
    // Octaves below the footprint (this one and all finer ones) contribute their mean 0.5.
    const float value =
        visible > 0.0f ? ValueNoise(x / period, y / period, seed + static_cast<uint32_t>(i) * 1013u) : 0.5f;
    sum += amplitude * (0.5f + (value - 0.5f) * visible);
    total += amplitude;
    amplitude *= 0.5f;
    period *= 0.5f;
  }
  return sum / total;
}

float FilteredPulse(float x, float period, float duty, float footprint) {
  const float xp = x / period;
  const float wp = footprint / period;
  if (wp < 1e-4f) return (xp - std::floor(xp)) < duty ? 1.0f : 0.0f;
  if (wp > 8.0f) return duty;  // many periods under the footprint: the mean
  const auto coverage = [duty](float t) {
    const float whole = std::floor(t);
    return whole * duty + std::min(t - whole, duty);
  };
  return Saturate((coverage(xp + 0.5f * wp) - coverage(xp - 0.5f * wp)) / wp);
}

float BandCoverage(float x, float half_width, float footprint) {
  if (footprint < 1e-4f) return std::abs(x) <= half_width ? 1.0f : 0.0f;
  const float overlap = std::min(x + 0.5f * footprint, half_width) - std::max(x - 0.5f * footprint, -half_width);
  return Saturate(overlap / footprint);
}

float DetailVisibility(float feature, float footprint) { return Saturate((feature / footprint - 1.0f) / 3.0f); }

Eigen::Vector3f SrgbToLinear(const Eigen::Vector3f& srgb) {
  return srgb.unaryExpr([](float c) { return std::pow(Saturate(c), 2.2f); });
}

Eigen::Vector3f HsvToSrgb(float h, float s, float v) {
  // OpenCV's float HSV convention: H in degrees [0, 360), S and V in [0, 1].
  const cv::Mat3f hsv(1, 1, cv::Vec3f((h - std::floor(h)) * 360.0f, Saturate(s), Saturate(v)));
  cv::Mat3f rgb;
  cv::cvtColor(hsv, rgb, cv::COLOR_HSV2RGB);
  const cv::Vec3f c = rgb(0, 0);
  return {c[0], c[1], c[2]};
}

}  // namespace kestrel::synth
