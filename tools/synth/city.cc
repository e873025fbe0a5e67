#include "tools/synth/city.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

#include "tools/synth/pattern.h"
#include "tools/synth/random.h"

namespace kestrel::synth {
namespace {

using Eigen::Vector2f;
using Eigen::Vector3f;

constexpr float kPi = static_cast<float>(M_PI);
constexpr float kMinBuildingHeight = 3.0f;

enum class Style { kHouse, kMidrise, kTower };
enum class Roof { kFlat, kGable, kHip };

struct RooftopUnit {
  Vector2f offset;  // in the building's frame (along, across)
  float length;
  float width;
  float height;
};

struct Building {
  Vector2f centre = Vector2f::Zero();
  float yaw = 0.0f;
  float length = 10.0f;  // >= width
  float width = 10.0f;
  float height = 10.0f;
  Roof roof = Roof::kFlat;
  float roof_rise = 0.0f;
  int wall = 0;
  int top = 0;  // the flat top, or the roof slopes
  std::vector<RooftopUnit> units;
};

Vector3f Srgb(float h, float s, float v) { return SrgbToLinear(HsvToSrgb(h, s, v)); }

// The x-y bounds of a yawed rectangle, over all heights.
Aabb FootprintBounds(const Vector2f& centre, float yaw, float length, float width) {
  const float ex = 0.5f * (length * std::abs(std::cos(yaw)) + width * std::abs(std::sin(yaw)));
  const float ey = 0.5f * (length * std::abs(std::sin(yaw)) + width * std::abs(std::cos(yaw)));
  Aabb box;
  box.Extend(Vector3f(centre.x() - ex, centre.y() - ey, 0.0f));
  box.Extend(Vector3f(centre.x() + ex, centre.y() + ey, 0.0f));
  return box;
}

class CityBuilder {
 public:
  CityBuilder(uint64_t seed, const CityOptions& options, const std::vector<Eigen::Vector3d>& keep_out)
      : options_(options), rng_(Random(seed).Fork(1)) {
    if (!(options.block_pitch > options.road_width + 2.0f * options.sidewalk_width + 8.0f)) {
      throw std::invalid_argument("city: block pitch " + std::to_string(options.block_pitch) +
                                  " m leaves less than 8 m between roads (" + std::to_string(options.road_width) +
                                  " m) and sidewalks (" + std::to_string(options.sidewalk_width) + " m)");
    }
    for (const Eigen::Vector3d& p : keep_out) keep_out_.push_back(p.cast<float>());
  }

  Scene Build(CityStats* stats) {
    LayOutGround();
    ChooseEnvironment();
    MakeSharedMaterials();
    for (int block = 0; block < static_cast<int>(scene_.ground.uses.size()); ++block) {
      switch (scene_.ground.uses[block]) {
        case BlockUse::kBuildings:
          BuildingBlock(block);
          break;
        case BlockUse::kPark:
          Park(block);
          break;
        case BlockUse::kPlaza:
          Plaza(block);
          break;
        case BlockUse::kParking:
          CarPark(block);
          break;
      }
    }
    Countryside();
    Skyline();
    scene_.Build();
    stats_.shapes = static_cast<int>(scene_.shapes().size());
    stats_.materials = materials_;
    if (stats != nullptr) *stats = stats_;
    return std::move(scene_);
  }

 private:
  float Uniform(double lo, double hi) { return static_cast<float>(rng_.Uniform(lo, hi)); }
  uint32_t Seed() { return static_cast<uint32_t>(rng_.Bits()); }
  int Add(Material m) {
    m.seed = Seed();
    ++materials_;
    return scene_.AddMaterial(m);
  }

  // The highest top allowed over `box` (its x-y extent): keep_out_margin below the lowest
  // keep-out point within the margin of it; +inf when there is none.
  float Ceiling(const Aabb& box) const {
    const float m = options_.keep_out_margin;
    float ceiling = kInfinity;
    for (const Vector3f& p : keep_out_) {
      if (p.x() >= box.lo.x() - m && p.x() <= box.hi.x() + m && p.y() >= box.lo.y() - m && p.y() <= box.hi.y() + m) {
        ceiling = std::min(ceiling, p.z() - m);
      }
    }
    return ceiling;
  }

  void AddShape(const Shape& shape) {
    const Aabb box = Bounds(shape);
    if (Ceiling(box) < box.hi.z()) {
      ++stats_.dropped;
      return;
    }
    scene_.AddShape(shape);
  }

  void LayOutGround() {
    GroundLayout& g = scene_.ground;
    g.block_pitch = options_.block_pitch;
    g.blocks_per_side = static_cast<int>(std::lround(CitySide(options_) / g.block_pitch));
    g.half_size = 0.5f * g.block_pitch * static_cast<float>(g.blocks_per_side);
    g.road_width = options_.road_width;
    g.sidewalk_width = options_.sidewalk_width;
    g.seed = Seed();
    g.field_size = Uniform(55.0, 90.0);
    g.field_angle = Uniform(-0.6, 0.6);
    g.asphalt = Srgb(0.6f, 0.05f, Uniform(0.25, 0.35));
    g.marking = Srgb(0.15f, 0.1f, 0.88f);
    g.sidewalk = Srgb(Uniform(0.05, 0.12), Uniform(0.05, 0.15), Uniform(0.6, 0.72));
    g.lot = Srgb(0.1f, 0.05f, Uniform(0.5, 0.62));
    g.grass = Srgb(Uniform(0.22, 0.3), Uniform(0.45, 0.65), Uniform(0.4, 0.55));
    g.dry_grass = Srgb(Uniform(0.12, 0.16), Uniform(0.35, 0.5), Uniform(0.5, 0.62));
    g.soil = Srgb(Uniform(0.07, 0.1), Uniform(0.35, 0.5), Uniform(0.35, 0.5));
    g.path = Srgb(0.11f, Uniform(0.2, 0.3), Uniform(0.65, 0.78));
    const int blocks = g.blocks_per_side * g.blocks_per_side;
    for (int i = 0; i < blocks; ++i) {
      const float pick = Uniform(0, 1);
      g.uses.push_back(pick < 0.6f    ? BlockUse::kBuildings
                       : pick < 0.75f ? BlockUse::kPark
                       : pick < 0.88f ? BlockUse::kPlaza
                                      : BlockUse::kParking);
      const float hue = Uniform(0, 1);
      g.plaza_tiles.push_back(Srgb(hue, Uniform(0.1, 0.35), Uniform(0.55, 0.85)));
      g.plaza_tiles.push_back(Srgb(hue + Uniform(0.2, 0.8), Uniform(0.1, 0.35), Uniform(0.4, 0.7)));
    }
    // Every city of four blocks or more has a park and a plaza (with its landmark).
    for (const BlockUse use : {BlockUse::kPark, BlockUse::kPlaza}) {
      if (blocks < 4 || std::count(g.uses.begin(), g.uses.end(), use) > 0) continue;
      for (int tries = 0; tries < 100; ++tries) {
        const int block = rng_.UniformInt(0, blocks - 1);
        if (g.uses[block] == BlockUse::kBuildings) {
          g.uses[block] = use;
          break;
        }
      }
    }
    for (int i = 0; i < 6; ++i) {
      static constexpr float kCropHues[6] = {0.25f, 0.3f, 0.14f, 0.1f, 0.2f, 0.08f};
      g.crops.push_back(Srgb(kCropHues[i] + Uniform(-0.02, 0.02), Uniform(0.35, 0.7), Uniform(0.35, 0.65)));
    }
  }

  void ChooseEnvironment() {
    Environment& e = scene_.environment;
    const float azimuth = Uniform(0, 2 * M_PI);
    const float elevation = Uniform(35, 60) * kPi / 180.0f;
    e.sun_direction =
        Vector3f(std::cos(elevation) * std::cos(azimuth), std::cos(elevation) * std::sin(azimuth), std::sin(elevation));
    e.cloud_cover = Uniform(0.15, 0.5);
    e.cloud_seed = Seed();
    e.visibility = Uniform(1800, 3500);
  }

  void MakeSharedMaterials() {
    Material unit;
    unit.pattern = Pattern::kMetalSeams;
    unit.colours[0] = Srgb(0.6f, 0.05f, 0.7f);
    unit.colours[1] = Srgb(0.6f, 0.05f, 0.5f);
    unit.scale_u = 0.6f;
    rooftop_unit_ = Add(unit);
    Material bark;
    bark.colours[0] = Srgb(0.07f, 0.5f, 0.3f);
    bark.roughness = 0.3f;
    bark_ = Add(bark);
    for (int i = 0; i < 4; ++i) {
      Material leaves;
      leaves.pattern = Pattern::kFoliage;
      const float hue = Uniform(0.2, 0.32);
      leaves.colours[0] = Srgb(hue, Uniform(0.5, 0.75), Uniform(0.35, 0.55));
      leaves.colours[1] = Srgb(hue + 0.02f, 0.7f, Uniform(0.12, 0.22));
      foliage_.push_back(Add(leaves));
    }
    for (int i = 0; i < 8; ++i) {
      Material paint;
      paint.colours[0] = Srgb(Uniform(0, 1), Uniform(0.0, 0.85), Uniform(0.2, 0.95));
      paint.roughness = 0.04f;
      car_paint_.push_back(Add(paint));
    }
    Material glass;
    glass.colours[0] = Srgb(0.6f, 0.3f, 0.2f);
    glass.roughness = 0.02f;
    car_glass_ = Add(glass);
  }

  int WallMaterial(Style style, float floor_height) {
    Material m;
    const float pick = Uniform(0, 1);
    Windows& w = m.windows;
    w.period_v = floor_height;
    w.fill_v = Uniform(0.45, 0.65);
    w.glass = Srgb(Uniform(0.5, 0.65), Uniform(0.1, 0.4), Uniform(0.15, 0.35));
    w.lit_share = Uniform(0.03, 0.2);
    switch (style) {
      case Style::kHouse:
        m.pattern = pick < 0.5f ? Pattern::kBrick : Pattern::kPlaster;
        w.period_u = Uniform(2.6, 3.4);
        w.fill_u = Uniform(0.35, 0.5);
        break;
      case Style::kMidrise:
        m.pattern = pick < 0.3f    ? Pattern::kPlaster
                    : pick < 0.55f ? Pattern::kBrick
                    : pick < 0.75f ? Pattern::kBands
                    : pick < 0.88f ? Pattern::kMosaic
                                   : Pattern::kPanels;
        w.period_u = Uniform(2.2, 3.6);
        w.fill_u = Uniform(0.4, 0.7);
        if (Uniform(0, 1) < 0.5f) {
          w.shop_height = 4.2f;
          w.shop_band = Srgb(Uniform(0, 1), Uniform(0.6, 0.9), Uniform(0.5, 0.8));
        }
        break;
      case Style::kTower:
        m.pattern = pick < 0.6f ? Pattern::kPanels : pick < 0.85f ? Pattern::kPlaster : Pattern::kBands;
        w.period_u = Uniform(1.6, 2.6);
        w.fill_u = Uniform(0.55, 0.8);
        break;
    }
    switch (m.pattern) {
      case Pattern::kBrick:
        m.colours[0] = Srgb(Uniform(0.0, 0.09), Uniform(0.45, 0.75), Uniform(0.4, 0.75));
        m.colours[1] = Srgb(0.1f, 0.1f, Uniform(0.6, 0.8));
        m.scale_u = 0.24f;
        m.scale_v = 0.08f;
        m.roughness = 0.1f;
        break;
      case Pattern::kBands: {
        const float hue = Uniform(0, 1);
        m.colours[0] = Srgb(hue, Uniform(0.05, 0.5), Uniform(0.6, 0.92));
        m.colours[1] = Srgb(hue + Uniform(0.3, 0.7), Uniform(0.05, 0.6), Uniform(0.25, 0.6));
        m.scale_v = floor_height;  // one band per floor: ribbon windows in the dark half
        m.roughness = 0.08f;
        break;
      }
      case Pattern::kMosaic:
        for (Vector3f& c : m.colours) c = Srgb(Uniform(0, 1), Uniform(0.5, 0.9), Uniform(0.5, 0.95));
        m.scale_u = m.scale_v = Uniform(1.5, 3.5);
        break;
      case Pattern::kPanels:
        m.colours[0] = Srgb(Uniform(0, 1) < 0.7f ? Uniform(0.5, 0.65) : Uniform(0.06, 0.12), Uniform(0.2, 0.5),
                            Uniform(0.25, 0.5));
        m.colours[1] = Srgb(0.6f, 0.05f, Uniform(0.1, 0.85));
        m.scale_u = Uniform(1.2, 2.0);
        m.scale_v = floor_height;
        w.period_u = 0.0f;  // the panels are the windows
        break;
      case Pattern::kPlaster:
      // A wall is never given a roof's or a plant's pattern; were it, it would be plaster.
      case Pattern::kGravel:
      case Pattern::kRoofTiles:
      case Pattern::kMetalSeams:
      case Pattern::kFoliage:
        m.colours[0] = Srgb(Uniform(0, 1), Uniform(0.05, 0.45), Uniform(0.55, 0.92));
        m.roughness = 0.12f;
        break;
    }
    return Add(m);
  }

  int RoofMaterial(bool pitched) {
    Material m;
    const float pick = Uniform(0, 1);
    if (pitched) {
      if (pick < 0.6f) {
        m.pattern = Pattern::kRoofTiles;
        m.colours[0] = pick < 0.4f ? Srgb(Uniform(0.0, 0.07), Uniform(0.5, 0.8), Uniform(0.35, 0.6))
                                   : Srgb(0.6f, Uniform(0.05, 0.2), Uniform(0.25, 0.4));
        m.scale_u = 0.3f;
        m.scale_v = 0.25f;
      } else {
        m.pattern = Pattern::kMetalSeams;
        m.colours[0] = Srgb(Uniform(0, 1), Uniform(0.2, 0.5), Uniform(0.3, 0.6));
        m.scale_u = 0.5f;
      }
      m.colours[1] = 0.5f * m.colours[0];
    } else if (pick < 0.6f) {
      m.pattern = Pattern::kGravel;
      m.colours[0] = Srgb(0.1f, 0.05f, Uniform(0.45, 0.65));
      m.colours[1] = Srgb(0.1f, 0.05f, Uniform(0.3, 0.45));
    } else if (pick < 0.8f) {
      m.pattern = Pattern::kMetalSeams;
      m.colours[0] = Srgb(0.6f, 0.05f, Uniform(0.5, 0.75));
      m.colours[1] = 0.7f * m.colours[0];
      m.scale_u = 1.0f;
    } else {
      m.pattern = Pattern::kFoliage;  // a green roof
      m.colours[0] = Srgb(0.25f, 0.5f, 0.5f);
      m.colours[1] = Srgb(0.2f, 0.6f, 0.25f);
    }
    return Add(m);
  }

  void AddBuilding(Building b) {
    const Aabb footprint = FootprintBounds(b.centre, b.yaw, b.length, b.width);
    const float ceiling = Ceiling(footprint);
    float top = b.height + (b.roof == Roof::kFlat ? 0.0f : b.roof_rise);
    for (const RooftopUnit& unit : b.units) top = std::max(top, b.height + unit.height);
    if (top > ceiling) {
      ++stats_.lowered;
      b.roof = Roof::kFlat;
      b.units.clear();
      b.height = std::min(b.height, ceiling);
      if (b.height < kMinBuildingHeight) {
        ++stats_.dropped;
        return;
      }
    }
    ++stats_.buildings;
    const int top_material = b.roof == Roof::kFlat ? b.top : b.wall;
    scene_.AddShape(MakeBox(b.centre, b.yaw, b.length, b.width, 0.0f, b.height, b.wall, top_material));
    if (b.roof == Roof::kGable) {
      scene_.AddShape(MakeGableRoof(b.centre, b.yaw, b.length, b.width, b.height, b.roof_rise, b.wall, b.top));
    } else if (b.roof == Roof::kHip) {
      scene_.AddShape(MakeHipRoof(b.centre, b.yaw, b.length, b.width, b.height, b.roof_rise, b.top));
    }
    const Vector2f along(std::cos(b.yaw), std::sin(b.yaw));
    const Vector2f across(-along.y(), along.x());
    for (const RooftopUnit& unit : b.units) {
      const Vector2f c = b.centre + unit.offset.x() * along + unit.offset.y() * across;
      scene_.AddShape(MakeBox(c, b.yaw, unit.length, unit.width, b.height, unit.height, rooftop_unit_, rooftop_unit_));
    }
  }

  // A building of `style` on the lot [lo, hi].
  void BuildingOnLot(const Vector2f& lo, const Vector2f& hi, Style style) {
    Vector2f size(hi.x() - lo.x() - Uniform(0.5, 2.0) - Uniform(0.5, 2.0),
                  hi.y() - lo.y() - Uniform(0.5, 2.0) - Uniform(0.5, 2.0));
    if (style == Style::kHouse) size = size.cwiseMin(Uniform(8, 13));
    if (size.minCoeff() < 5.0f) return;
    Building b;
    b.centre = 0.5f * (lo + hi);
    b.length = size.maxCoeff();
    b.width = size.minCoeff();
    b.yaw = size.x() >= size.y() ? 0.0f : 0.5f * kPi;
    if (Uniform(0, 1) < 0.2f) {
      // A few buildings stand askew: turn and shrink until the footprint fits the lot again.
      const float turn = Uniform(-25, 25) * kPi / 180.0f;
      const float c = std::abs(std::cos(turn)), s = std::abs(std::sin(turn));
      const float scale =
          std::min(1.0f, std::min(b.length / (b.length * c + b.width * s), b.width / (b.length * s + b.width * c)));
      b.yaw += turn;
      b.length *= scale;
      b.width *= scale;
    }
    // Towers go only where no flight passes over them; elsewhere the lot takes a mid-rise.
    const float ceiling = Ceiling(FootprintBounds(b.centre, b.yaw, b.length, b.width));
    const float floor_height = style == Style::kHouse ? 3.0f : style == Style::kMidrise ? Uniform(3.1, 3.6) : 3.6f;
    int floors = style == Style::kHouse     ? rng_.UniformInt(2, 3)
                 : style == Style::kMidrise ? rng_.UniformInt(3, 8)
                                            : rng_.UniformInt(12, 25);
    if (style == Style::kTower && static_cast<float>(floors) * floor_height + 4.0f > ceiling) {
      style = Style::kMidrise;
      floors = rng_.UniformInt(3, 8);
    }
    b.wall = WallMaterial(style, floor_height);
    b.height = static_cast<float>(floors) * floor_height + scene_.material(b.wall).windows.shop_height + 0.6f;
    if (style == Style::kHouse) {
      b.roof = Uniform(0, 1) < 0.6f ? Roof::kGable : Roof::kHip;
      b.roof_rise = std::tan(Uniform(25, 45) * kPi / 180.0f) * 0.5f * b.width;
      b.top = RoofMaterial(true);
      return AddBuilding(b);
    }
    if (style == Style::kTower && Uniform(0, 1) < 0.4f) {
      b.roof = Roof::kHip;  // a pyramid crown
      b.roof_rise = Uniform(0.2, 0.6) * b.width;
      b.top = RoofMaterial(true);
      return AddBuilding(b);
    }
    b.top = RoofMaterial(false);
    const int units = rng_.UniformInt(0, 3);
    for (int i = 0; i < units; ++i) {
      RooftopUnit unit{Vector2f::Zero(), Uniform(1.5, 4.0), Uniform(1.5, 4.0), Uniform(1.0, 3.0)};
      const float room_a = 0.5f * (b.length - unit.length) - 0.5f, room_b = 0.5f * (b.width - unit.width) - 0.5f;
      if (room_a <= 0.0f || room_b <= 0.0f) continue;
      unit.offset = Vector2f(Uniform(-room_a, room_a), Uniform(-room_b, room_b));
      b.units.push_back(unit);
    }
    AddBuilding(b);
  }

  void BuildingBlock(int block) {
    Vector2f lo, hi;
    scene_.ground.BlockInterior(block, &lo, &hi);
    const auto style = [this] {
      const float pick = Uniform(0, 1);
      return pick < 0.35f ? Style::kHouse : pick < 0.85f ? Style::kMidrise : Style::kTower;
    };
    const float layout = Uniform(0, 1);
    if (layout < 0.3f) {
      BuildingOnLot(lo, hi, style());
    } else if (layout < 0.7f) {
      const int axis = rng_.UniformInt(0, 1);
      const float split = lo[axis] + Uniform(0.35, 0.65) * (hi[axis] - lo[axis]);
      Vector2f mid_hi = hi, mid_lo = lo;
      mid_hi[axis] = split;
      mid_lo[axis] = split;
      BuildingOnLot(lo, mid_hi, style());
      BuildingOnLot(mid_lo, hi, style());
    } else {
      const Vector2f mid = 0.5f * (lo + hi);
      BuildingOnLot(lo, mid, style());
      BuildingOnLot(Vector2f(mid.x(), lo.y()), Vector2f(hi.x(), mid.y()), style());
      BuildingOnLot(Vector2f(lo.x(), mid.y()), Vector2f(mid.x(), hi.y()), style());
      BuildingOnLot(mid, hi, style());
    }
  }

  void Tree(const Vector2f& at, float scale = 1.0f) {
    const float trunk = Uniform(1.8, 3.5) * scale;
    const float crown = Uniform(1.8, 3.8) * scale;
    AddShape(VerticalCylinder(at, Uniform(0.2, 0.4) * scale, 0.0f, trunk + 0.5f * crown, bark_, bark_));
    AddShape(Sphere(Vector3f(at.x(), at.y(), trunk + 0.7f * crown), crown,
                    foliage_[rng_.UniformInt(0, static_cast<int>(foliage_.size()) - 1)]));
  }

  void Park(int block) {
    Vector2f lo, hi;
    scene_.ground.BlockInterior(block, &lo, &hi);
    const int trees = rng_.UniformInt(5, 12);
    for (int i = 0; i < trees; ++i) Tree(Vector2f(Uniform(lo.x() + 3, hi.x() - 3), Uniform(lo.y() + 3, hi.y() - 3)));
  }

  void Plaza(int block) {
    Vector2f lo, hi;
    scene_.ground.BlockInterior(block, &lo, &hi);
    const Vector2f c = 0.5f * (lo + hi);
    for (const Vector2f& corner : {Vector2f(lo.x() + 2, lo.y() + 2), Vector2f(hi.x() - 2, hi.y() - 2),
                                   Vector2f(lo.x() + 2, hi.y() - 2), Vector2f(hi.x() - 2, lo.y() + 2)}) {
      if (Uniform(0, 1) < 0.7f) Tree(corner, 0.8f);
    }
    const float pick = Uniform(0, 1);
    const float radius = Uniform(3, 6);
    Aabb site = FootprintBounds(c, 0.0f, 2.0f * radius + 2.0f, 2.0f * radius + 2.0f);
    const float room = Ceiling(site);
    if (pick < 0.5f && room > 16.0f) {
      // A round tower crowned by a dome or a cone.
      const bool dome = Uniform(0, 1) < 0.5f;
      const float crown = dome ? radius : Uniform(1.5, 3.0) * radius;
      const float height = std::min(Uniform(15, 40), room - crown);
      Material m;
      m.pattern = Uniform(0, 1) < 0.5f ? Pattern::kBrick : Pattern::kBands;
      m.colours[0] = Srgb(Uniform(0.0, 0.15), Uniform(0.2, 0.6), Uniform(0.5, 0.85));
      m.colours[1] = Srgb(Uniform(0, 1), Uniform(0.1, 0.5), Uniform(0.3, 0.6));
      m.scale_u = 0.24f;
      m.scale_v = m.pattern == Pattern::kBrick ? 0.08f : Uniform(2, 5);
      m.windows.period_u = Uniform(4, 7);
      m.windows.period_v = Uniform(4, 6);
      m.windows.fill_u = 0.3f;
      const int wall = Add(m);
      const int roof = RoofMaterial(true);
      scene_.AddShape(VerticalCylinder(c, radius, 0.0f, height, wall, roof));
      if (dome) {
        scene_.AddShape(Sphere(Vector3f(c.x(), c.y(), height), radius, roof));
      } else {
        scene_.AddShape(MakeSpire(c, radius * 1.05f, 12, height, crown, roof));
      }
      ++stats_.buildings;
    } else if (room > 14.0f) {
      // An obelisk or clock tower with a pyramid top.
      const float side = Uniform(3, 5);
      const float rise = Uniform(3, 8);
      const float height = std::min(Uniform(20, 45), room - rise);
      Building b;
      b.centre = c;
      b.yaw = Uniform(0, 0.5 * M_PI);
      b.length = b.width = side;
      b.height = height;
      b.roof = Roof::kHip;
      b.roof_rise = rise;
      b.wall = WallMaterial(Style::kTower, Uniform(4, 6));
      b.top = RoofMaterial(true);
      AddBuilding(b);
    } else {
      // A monument: a pedestal with a sphere.
      Material stone;
      stone.colours[0] = Srgb(0.1f, 0.1f, Uniform(0.6, 0.8));
      const int pedestal = Add(stone);
      Material bronze;
      bronze.colours[0] = Srgb(Uniform(0.08, 0.45), 0.5f, 0.5f);
      bronze.roughness = 0.3f;
      AddShape(MakeBox(c, 0.0f, 4.0f, 4.0f, 0.0f, 2.0f, pedestal, pedestal));
      AddShape(Sphere(Vector3f(c.x(), c.y(), 3.8f), 1.8f, Add(bronze)));
    }
  }

  void Car(const Vector2f& at, float yaw) {
    const int paint = car_paint_[rng_.UniformInt(0, static_cast<int>(car_paint_.size()) - 1)];
    AddShape(MakeBox(at, yaw, 4.3f, 1.8f, 0.2f, 0.8f, paint, paint));
    AddShape(MakeBox(at, yaw, 2.3f, 1.6f, 1.0f, 0.5f, car_glass_, paint));
  }

  void CarPark(int block) {
    Vector2f lo, hi;
    scene_.ground.BlockInterior(block, &lo, &hi);
    // Stalls as painted in ground.cc: rows 5 m deep every 10 m starting 1 m in, 2.5 m wide.
    for (float row = lo.y() + 1.0f; row + 5.0f <= hi.y(); row += 10.0f) {
      for (float x = lo.x(); x + 2.5f <= hi.x(); x += 2.5f) {
        if (Uniform(0, 1) < 0.45f) Car(Vector2f(x + 1.25f, row + 2.5f), 0.5f * kPi);
      }
    }
  }

  // Farms and woods between the city and the skyline.
  void Countryside() {
    const float inner = scene_.ground.half_size + 25.0f;
    const int farms = rng_.UniformInt(6, 10);
    for (int i = 0; i < farms; ++i) {
      const float angle = Uniform(0, 2 * M_PI), distance = Uniform(inner, 300);
      Building b;
      b.centre = distance * Vector2f(std::cos(angle), std::sin(angle));
      b.yaw = Uniform(0, M_PI);
      b.length = Uniform(10, 25);
      b.width = Uniform(6, std::min(b.length, 12.0f));
      b.height = Uniform(4, 8);
      b.roof = Roof::kGable;
      b.roof_rise = Uniform(0.3, 0.6) * b.width;
      b.wall = WallMaterial(Style::kHouse, 3.0f);
      b.top = RoofMaterial(true);
      AddBuilding(b);
    }
    const int woods = rng_.UniformInt(6, 10);
    for (int i = 0; i < woods; ++i) {
      const float angle = Uniform(0, 2 * M_PI), distance = Uniform(inner + 20, 400);
      const Vector2f centre = distance * Vector2f(std::cos(angle), std::sin(angle));
      const int trees = rng_.UniformInt(5, 12);
      for (int t = 0; t < trees; ++t) Tree(centre + Vector2f(Uniform(-20, 20), Uniform(-20, 20)), 1.3f);
    }
  }

  // Far landmarks: tower clusters, radio masts and hills that tell the directions apart.
  void Skyline() {
    const int clusters = rng_.UniformInt(4, 6);
    for (int i = 0; i < clusters; ++i) {
      const float angle = (static_cast<float>(i) + Uniform(0.15, 0.85)) * 2.0f * kPi / static_cast<float>(clusters);
      const Vector2f centre = Uniform(350, 800) * Vector2f(std::cos(angle), std::sin(angle));
      const int towers = rng_.UniformInt(4, 10);
      for (int t = 0; t < towers; ++t) {
        Building b;
        b.centre = centre + Vector2f(Uniform(-60, 60), Uniform(-60, 60));
        b.yaw = Uniform(0, M_PI);
        b.length = Uniform(14, 35);
        b.width = Uniform(12, b.length);
        const float floor_height = 3.6f;
        b.height = static_cast<float>(rng_.UniformInt(4, 28)) * floor_height;
        b.wall = WallMaterial(Style::kTower, floor_height);
        b.top = RoofMaterial(false);
        AddBuilding(b);
      }
    }
    Material mast;
    mast.pattern = Pattern::kBands;
    mast.colours[0] = Srgb(0.0f, 0.85f, 0.8f);
    mast.colours[1] = Srgb(0.0f, 0.0f, 0.9f);
    mast.scale_v = 20.0f;
    const int mast_material = Add(mast);
    for (int i = 0; i < 2; ++i) {
      const float angle = Uniform(0, 2 * M_PI);
      const Vector2f at = Uniform(300, 700) * Vector2f(std::cos(angle), std::sin(angle));
      const float height = Uniform(90, 160);
      AddShape(VerticalCylinder(at, 1.2f, 0.0f, height, mast_material, mast_material));
      AddShape(Sphere(Vector3f(at.x(), at.y(), height), 3.0f, mast_material));
    }
    const int hills = rng_.UniformInt(5, 8);
    for (int i = 0; i < hills; ++i) {
      Material rock;
      rock.pattern = Pattern::kFoliage;
      rock.colours[0] = Srgb(Uniform(0.2, 0.35), Uniform(0.3, 0.6), Uniform(0.3, 0.5));
      rock.colours[1] = Srgb(Uniform(0.08, 0.15), Uniform(0.2, 0.4), Uniform(0.25, 0.4));
      const float angle = Uniform(0, 2 * M_PI), distance = Uniform(1500, 3500), radius = Uniform(500, 1200);
      AddShape(
          Sphere(Vector3f(distance * std::cos(angle), distance * std::sin(angle), -0.82f * radius), radius, Add(rock)));
    }
  }

  CityOptions options_;
  Random rng_;
  std::vector<Vector3f> keep_out_;
  Scene scene_;
  CityStats stats_;
  int materials_ = 0;
  int rooftop_unit_ = 0;
  int bark_ = 0;
  int car_glass_ = 0;
  std::vector<int> foliage_;
  std::vector<int> car_paint_;
};

}  // namespace

float CitySide(const CityOptions& options) {
  return static_cast<float>(std::max(1L, std::lround(options.size / options.block_pitch))) * options.block_pitch;
}

Scene GenerateCity(uint64_t seed, const CityOptions& options, const std::vector<Eigen::Vector3d>& keep_out,
                   CityStats* stats) {
  return CityBuilder(seed, options, keep_out).Build(stats);
}

}  // namespace kestrel::synth
