#include "tools/synth/material.h"

#include <cmath>

#include "tools/synth/pattern.h"
#include "tools/synth/random.h"

namespace kestrel::synth {
namespace {

using Eigen::Vector3f;

uint32_t CellIndex(float x) { return static_cast<uint32_t>(static_cast<int32_t>(std::floor(x))); }

// A per-cell brightness factor around 1 (+- amount), faded to 1 where cells are below the footprint.
float CellVariation(uint32_t h, float amount, float cell, float footprint) {
  return 1.0f + amount * (2.0f * HashToUnit(h) - 1.0f) * DetailVisibility(cell, footprint);
}

Vector3f BasePattern(const Material& m, const SurfaceHit& hit, float footprint) {
  const float u = hit.uv.x();
  const float v = hit.uv.y();
  const uint32_t seed = m.seed + static_cast<uint32_t>(hit.face) * 7919u;
  const auto& c = m.colours;
  switch (m.pattern) {
    case Pattern::kPlaster: {
      const float n = Fbm(u, v, 4.0f, 5, footprint, seed);
      return c[0] * (1.0f + m.roughness * (2.0f * n - 1.0f));
    }
    case Pattern::kBrick: {
      // Every other row is offset by half a brick.
      const float row = std::floor(v / m.scale_v);
      const float shifted = u + (std::fmod(std::abs(row), 2.0f) == 1.0f ? 0.5f * m.scale_u : 0.0f);
      const float brick =
          FilteredPulse(shifted, m.scale_u, 0.9f, footprint) * FilteredPulse(v, m.scale_v, 0.82f, footprint);
      const float shade =
          CellVariation(Hash(CellIndex(shifted / m.scale_u), CellIndex(row), seed), 0.18f, m.scale_u, footprint);
      const float n = Fbm(u, v, 6.0f, 3, footprint, seed + 1);
      return Mix(c[1], c[0] * shade, brick) * (1.0f + m.roughness * (2.0f * n - 1.0f));
    }
    case Pattern::kBands: {
      const float band = FilteredPulse(v, m.scale_v, 0.5f, footprint);
      const float n = Fbm(u, v, 3.0f, 4, footprint, seed);
      return Mix(c[1], c[0], band) * (1.0f + m.roughness * (2.0f * n - 1.0f));
    }
    case Pattern::kMosaic: {
      const uint32_t h = Hash(CellIndex(u / m.scale_u), CellIndex(v / m.scale_v), seed);
      const Vector3f mean = 0.25f * (c[0] + c[1] + c[2] + c[3]);
      return Mix(mean, c[h & 3u], DetailVisibility(std::min(m.scale_u, m.scale_v), footprint));
    }
    case Pattern::kPanels: {
      const float panel = FilteredPulse(u, m.scale_u, 0.92f, footprint) * FilteredPulse(v, m.scale_v, 0.85f, footprint);
      const uint32_t h = Hash(CellIndex(u / m.scale_u), CellIndex(v / m.scale_v), seed);
      // Glass brightens towards the top of the building (it mirrors more sky there).
      const float sky = 0.7f + 0.6f * Saturate(v / std::max(hit.face_size.y(), 1.0f));
      return Mix(c[1], c[0] * sky * CellVariation(h, 0.15f, m.scale_u, footprint), panel);
    }
    case Pattern::kGravel: {
      const float n = Fbm(u, v, 2.0f, 5, footprint, seed);
      const float stain = Fbm(u, v, 15.0f, 2, footprint, seed + 5);
      return Mix(c[0], c[1], n) * (0.8f + 0.4f * stain);
    }
    case Pattern::kRoofTiles: {
      const float row = std::floor(v / m.scale_v);
      const float shifted = u + (std::fmod(std::abs(row), 2.0f) == 1.0f ? 0.5f * m.scale_u : 0.0f);
      // The lower edge of each row is in shadow: a dark strip over the bottom fifth of the row.
      const float lit = FilteredPulse(v - 0.2f * m.scale_v, m.scale_v, 0.8f, footprint);
      const float shade =
          CellVariation(Hash(CellIndex(shifted / m.scale_u), CellIndex(row), seed), 0.15f, m.scale_u, footprint);
      const float n = Fbm(u, v, 8.0f, 2, footprint, seed + 3);
      return Mix(c[1], c[0] * shade, lit) * (0.85f + 0.3f * n);
    }
    case Pattern::kMetalSeams: {
      const float sheet = FilteredPulse(u, m.scale_u, 0.9f, footprint);
      const float n = Fbm(u, v, 10.0f, 2, footprint, seed);
      return Mix(c[1], c[0], sheet) * (0.9f + 0.2f * n);
    }
    case Pattern::kFoliage: {
      const float n = Fbm(u, v, 1.5f, 4, footprint, seed);
      return Mix(c[1], c[0], SmoothStep(0.3f, 0.7f, n));
    }
  }
  return c[0];
}

// The windows' colour and coverage at (u, v) of a wall with the given windows.
float WindowCoverage(const Windows& w, const SurfaceHit& hit, float footprint, uint32_t seed, Vector3f* colour) {
  const float u = hit.uv.x();
  const float v = hit.uv.y();
  const Eigen::Vector2f size = hit.face_size;
  if (v < w.shop_height) {
    // Shop floor: wide windows from 0.4 m up to 75% of the floor, a coloured band above.
    const float band = Saturate((v - 0.82f * w.shop_height) / std::max(footprint, 1e-3f) + 0.5f);
    const float glass = FilteredPulse(u - 0.3f, 4.0f, 0.85f, footprint) *
                        BandCoverage(v - 0.4f * w.shop_height, 0.35f * w.shop_height, footprint);
    *colour = Mix(w.glass * 1.6f, w.shop_band, band / std::max(band + glass, 1e-3f));
    return Saturate(band + glass);
  }
  // Windows only in whole cells: centre the columns on the face and skip a partial top floor.
  const int columns = static_cast<int>(size.x() / w.period_u);
  const float margin = 0.5f * (size.x() - static_cast<float>(columns) * w.period_u);
  const float uc = u - margin;
  const float vc = v - w.shop_height;
  const float top = size.y() - w.shop_height;
  const int floors = static_cast<int>(top / w.period_v);
  if (columns < 1 || floors < 1 || uc < 0.0f || uc >= static_cast<float>(columns) * w.period_u || vc < 0.0f ||
      vc >= static_cast<float>(floors) * w.period_v) {
    return 0.0f;
  }
  const float cover = FilteredPulse(uc - 0.5f * (1.0f - w.fill_u) * w.period_u, w.period_u, w.fill_u, footprint) *
                      FilteredPulse(vc - 0.45f * (1.0f - w.fill_v) * w.period_v, w.period_v, w.fill_v, footprint);
  const uint32_t h = Hash(CellIndex(uc / w.period_u), CellIndex(vc / w.period_v), seed);
  const float visible = DetailVisibility(w.period_u, footprint);
  const bool lit = HashToUnit(h) < w.lit_share;
  const Vector3f pane = lit ? w.lit : w.glass * (0.6f + 1.2f * HashToUnit(Hash(h)));
  const Vector3f mean = Mix(w.glass * 1.2f, w.lit, w.lit_share);
  *colour = Mix(mean, pane, visible);
  return cover;
}

}  // namespace

Vector3f Albedo(const Material& material, const SurfaceHit& hit, float footprint) {
  Vector3f colour = BasePattern(material, hit, footprint);
  // Windows are on walls only (roof slopes and flat tops have normals with n_z > 0.5).
  if (material.windows.period_u > 0.0f && hit.normal.z() < 0.5f && hit.normal.z() > -0.5f) {
    Vector3f window = Vector3f::Zero();
    const float cover =
        WindowCoverage(material.windows, hit, footprint, material.seed + static_cast<uint32_t>(hit.face), &window);
    colour = Mix(colour, window, cover);
  }
  return colour.cwiseMax(0.0f);
}

}  // namespace kestrel::synth
