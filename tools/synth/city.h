// Procedural scenes: a small city of blocks (buildings of three styles with procedural facades
// and roofs, parks with trees, plazas with a landmark, car parks with cars), farms and woods
// around it, and far away a skyline of tower clusters, radio masts and hills under a sky with
// sun and clouds. Everything follows from the seed.
#ifndef KESTREL_TOOLS_SYNTH_CITY_H_
#define KESTREL_TOOLS_SYNTH_CITY_H_

#include <Eigen/Core>
#include <cstdint>
#include <vector>

#include "tools/synth/scene.h"

namespace kestrel::synth {

struct CityOptions {
  float size = 160.0f;  // side of the square city (m), rounded to whole blocks
  float block_pitch = 40.0f;
  float road_width = 10.0f;
  float sidewalk_width = 2.5f;
  // No shape's bounding box comes within this distance of a keep-out point (a camera centre).
  float keep_out_margin = 4.0f;
};

// The city's side after rounding to whole blocks: max(1, round(size / pitch)) * pitch.
float CitySide(const CityOptions& options);

struct CityStats {
  int shapes = 0;
  int materials = 0;
  int buildings = 0;
  int lowered = 0;  // buildings cut down below a flight
  int dropped = 0;  // shapes left out because a flight passes through them
};

// The scene for `seed`. Buildings under a keep-out point are lowered to keep_out_margin below
// it (or left out when less than 3 m would remain); other shapes in the way are left out.
Scene GenerateCity(uint64_t seed, const CityOptions& options, const std::vector<Eigen::Vector3d>& keep_out,
                   CityStats* stats = nullptr);

}  // namespace kestrel::synth

#endif  // KESTREL_TOOLS_SYNTH_CITY_H_
