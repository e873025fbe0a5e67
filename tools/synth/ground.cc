#include "tools/synth/ground.h"

#include <algorithm>
#include <cmath>

#include "tools/synth/pattern.h"
#include "tools/synth/random.h"

namespace kestrel::synth {
namespace {

using Eigen::Vector3f;

// Signed offset of x from the nearest city grid line, and that line's index.
float GridOffset(const GroundLayout& g, float x, int* line) {
  const float k = std::round((x + g.half_size) / g.block_pitch);
  *line = static_cast<int>(k);
  return x + g.half_size - k * g.block_pitch;
}

Vector3f Asphalt(const GroundLayout& g, float x, float y, float footprint) {
  const float n = Fbm(x, y, 3.0f, 4, footprint, g.seed + 11);
  const float patches = Fbm(x, y, 25.0f, 2, footprint, g.seed + 12);
  return g.asphalt * (0.85f + 0.2f * n + 0.2f * patches);
}

// A road along the grid line at `across` (distance from the road's centre line), with `along`
// the coordinate along it: asphalt, a dashed centre line and two edge lines.
Vector3f Road(const GroundLayout& g, float across, float along, float x, float y, float footprint) {
  const float half = 0.5f * g.road_width;
  const float centre = BandCoverage(across, 0.08f, footprint) * FilteredPulse(along, 6.0f, 0.5f, footprint);
  const float edges = BandCoverage(std::abs(across) - (half - 0.4f), 0.07f, footprint);
  return Mix(Asphalt(g, x, y, footprint), g.marking, Saturate(centre + edges));
}

Vector3f Sidewalk(const GroundLayout& g, float x, float y, float footprint) {
  const float joints =
      1.0f - (1.0f - FilteredPulse(x, 1.5f, 0.95f, footprint)) - (1.0f - FilteredPulse(y, 1.5f, 0.95f, footprint));
  const float n = Fbm(x, y, 5.0f, 2, footprint, g.seed + 21);
  return g.sidewalk * (0.75f + 0.25f * Saturate(joints)) * (0.9f + 0.2f * n);
}

Vector3f Grass(const GroundLayout& g, float x, float y, float footprint) {
  const float n = Fbm(x, y, 6.0f, 5, footprint, g.seed + 31);
  const float dry = Fbm(x, y, 60.0f, 2, footprint, g.seed + 32);
  return Mix(g.grass, g.dry_grass, SmoothStep(0.35f, 0.75f, dry)) * (0.75f + 0.5f * n);
}

Vector3f BlockGround(const GroundLayout& g, int block, float x, float y, float footprint) {
  Eigen::Vector2f lo, hi;
  g.BlockInterior(block, &lo, &hi);
  const Eigen::Vector2f local(x - lo.x(), y - lo.y());
  const Eigen::Vector2f size = hi - lo;
  switch (g.uses[block]) {
    case BlockUse::kBuildings: {
      const float n = Fbm(x, y, 4.0f, 4, footprint, g.seed + 41);
      return g.lot * (0.85f + 0.3f * n);
    }
    case BlockUse::kPark: {
      // Two gravel paths along the diagonals.
      const float diagonal = size.norm();
      const float d1 = (local.x() * size.y() - local.y() * size.x()) / diagonal;
      const float d2 = (local.x() * size.y() - (size.y() - local.y()) * size.x()) / diagonal;
      const float path = Saturate(BandCoverage(d1, 1.0f, footprint) + BandCoverage(d2, 1.0f, footprint));
      return Mix(Grass(g, x, y, footprint), g.path, path);
    }
    case BlockUse::kPlaza: {
      // A checkerboard of 2 m tiles in the block's two colours (the filtered product of two
      // square waves: c = 1/2 + 2 (p_x - 1/2)(p_y - 1/2)).
      const float px = FilteredPulse(local.x(), 4.0f, 0.5f, footprint);
      const float py = FilteredPulse(local.y(), 4.0f, 0.5f, footprint);
      const float checker = 0.5f + 2.0f * (px - 0.5f) * (py - 0.5f);
      const Vector3f& a = g.plaza_tiles[2 * block];
      const Vector3f& b = g.plaza_tiles[2 * block + 1];
      const float n = Fbm(x, y, 8.0f, 2, footprint, g.seed + 51);
      return Mix(a, b, checker) * (0.9f + 0.2f * n);
    }
    case BlockUse::kParking: {
      // Rows of 2.5 m stalls facing 5 m aisles, painted lines between stalls.
      const float row = FilteredPulse(local.y() - 1.0f, 10.0f, 0.5f, footprint);
      const float stalls = 1.0f - FilteredPulse(local.x(), 2.5f, 0.94f, footprint);
      return Mix(Asphalt(g, x, y, footprint), g.marking, row * stalls);
    }
  }
  return g.lot;
}

Vector3f Fields(const GroundLayout& g, float x, float y, float footprint) {
  const float c = std::cos(g.field_angle), s = std::sin(g.field_angle);
  const float fx = c * x + s * y;
  const float fy = -s * x + c * y;
  const uint32_t h = Hash(static_cast<uint32_t>(static_cast<int32_t>(std::floor(fx / g.field_size))),
                          static_cast<uint32_t>(static_cast<int32_t>(std::floor(fy / g.field_size))), g.seed + 61);
  const Vector3f& crop = g.crops[h % g.crops.size()];
  // Furrows along one of the field's axes, 1.5 to 4 m apart.
  const float period = 1.5f + 2.5f * HashToUnit(Hash(h));
  const float furrow = FilteredPulse((h & 16u) != 0 ? fx : fy, period, 0.5f, footprint);
  const float n = Fbm(x, y, 12.0f, 4, footprint, g.seed + 62);
  const float tone = Fbm(x, y, 250.0f, 2, footprint, g.seed + 63);
  const Vector3f field = crop * (0.85f + 0.15f * furrow) * (0.8f + 0.4f * n) * (0.8f + 0.4f * tone);
  // Tracks between the fields.
  const float hx = fx / g.field_size - std::round(fx / g.field_size);
  const float hy = fy / g.field_size - std::round(fy / g.field_size);
  const float track =
      Saturate(BandCoverage(hx * g.field_size, 1.0f, footprint) + BandCoverage(hy * g.field_size, 1.0f, footprint));
  return Mix(field, g.soil, track);
}

}  // namespace

int GroundLayout::BlockAt(float x, float y) const {
  const int ix = static_cast<int>(std::floor((x + half_size) / block_pitch));
  const int iy = static_cast<int>(std::floor((y + half_size) / block_pitch));
  if (ix < 0 || iy < 0 || ix >= blocks_per_side || iy >= blocks_per_side) return -1;
  return iy * blocks_per_side + ix;
}

void GroundLayout::BlockInterior(int index, Eigen::Vector2f* lo, Eigen::Vector2f* hi) const {
  const int ix = index % blocks_per_side;
  const int iy = index / blocks_per_side;
  const float inset = 0.5f * road_width + sidewalk_width;
  *lo = Eigen::Vector2f(-half_size + static_cast<float>(ix) * block_pitch + inset,
                        -half_size + static_cast<float>(iy) * block_pitch + inset);
  *hi = *lo + Eigen::Vector2f::Constant(block_pitch - 2.0f * inset);
}

Vector3f GroundAlbedo(const GroundLayout& g, float x, float y, float footprint) {
  const float road_half = 0.5f * g.road_width;
  const float city = g.half_size + road_half + g.sidewalk_width;
  if (std::abs(x) > city || std::abs(y) > city) return Fields(g, x, y, footprint);
  int line_x = 0, line_y = 0;
  const float off_x = GridOffset(g, x, &line_x);  // from the nearest north-south road's centre
  const float off_y = GridOffset(g, y, &line_y);
  const bool on_x = std::abs(off_x) < road_half;
  const bool on_y = std::abs(off_y) < road_half;
  if (on_x && on_y) return Asphalt(g, x, y, footprint);  // crossings carry no markings
  if (on_x) return Road(g, off_x, y, x, y, footprint);
  if (on_y) return Road(g, off_y, x, x, y, footprint);
  if (std::abs(off_x) < road_half + g.sidewalk_width || std::abs(off_y) < road_half + g.sidewalk_width) {
    return Sidewalk(g, x, y, footprint);
  }
  const int block = g.BlockAt(x, y);
  if (block < 0) return Grass(g, x, y, footprint);
  return BlockGround(g, block, x, y, footprint);
}

}  // namespace kestrel::synth
