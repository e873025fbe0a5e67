// The ground plane z = 0: a city grid of blocks separated by roads with markings and sidewalks
// (each block a building lot, park, plaza or car park), surrounded by fields.
#ifndef KESTREL_TOOLS_SYNTH_GROUND_H_
#define KESTREL_TOOLS_SYNTH_GROUND_H_

#include <Eigen/Core>
#include <cstdint>
#include <vector>

namespace kestrel::synth {

enum class BlockUse : uint8_t { kBuildings, kPark, kPlaza, kParking };

struct GroundLayout {
  // The city covers [-half_size, half_size]^2: blocks_per_side^2 blocks of block_pitch metres,
  // roads centred on the grid lines x, y = -half_size + k block_pitch.
  int blocks_per_side = 4;
  float block_pitch = 40.0f;
  float half_size = 80.0f;
  float road_width = 10.0f;
  float sidewalk_width = 2.5f;
  std::vector<BlockUse> uses;  // row-major, index iy * blocks_per_side + ix
  uint32_t seed = 0;
  float field_size = 70.0f;  // countryside field cells (m)
  float field_angle = 0.3f;  // rotation of the field grid (rad)
  // Linear colours.
  Eigen::Vector3f asphalt = Eigen::Vector3f::Constant(0.05f);
  Eigen::Vector3f marking = Eigen::Vector3f::Constant(0.75f);
  Eigen::Vector3f sidewalk = Eigen::Vector3f::Constant(0.35f);
  Eigen::Vector3f lot = Eigen::Vector3f::Constant(0.25f);
  Eigen::Vector3f grass = Eigen::Vector3f(0.1f, 0.2f, 0.05f);
  Eigen::Vector3f dry_grass = Eigen::Vector3f(0.25f, 0.22f, 0.1f);
  Eigen::Vector3f soil = Eigen::Vector3f(0.15f, 0.1f, 0.05f);
  Eigen::Vector3f path = Eigen::Vector3f(0.4f, 0.35f, 0.25f);
  std::vector<Eigen::Vector3f> plaza_tiles;                                    // two per block (used by plazas)
  std::vector<Eigen::Vector3f> crops = {Eigen::Vector3f(0.2f, 0.25f, 0.08f)};  // field colours, at least one

  // The block containing (x, y), or -1 outside the blocks.
  int BlockAt(float x, float y) const;
  // The interior of block `index` (inside its sidewalks): [lo, hi] in x and y.
  void BlockInterior(int index, Eigen::Vector2f* lo, Eigen::Vector2f* hi) const;
};

// The ground's albedo (linear RGB) at (x, y), seen through a footprint of `footprint` metres.
Eigen::Vector3f GroundAlbedo(const GroundLayout& layout, float x, float y, float footprint);

}  // namespace kestrel::synth

#endif  // KESTREL_TOOLS_SYNTH_GROUND_H_
