// Surface materials of the synthetic scene: a base pattern (plaster, brick, bands, mosaic,
// glass panels, roof coverings, foliage) with an optional grid of windows, evaluated at the
// hit's surface coordinates and footprint (tools/synth/pattern.h).
#ifndef KESTREL_TOOLS_SYNTH_MATERIAL_H_
#define KESTREL_TOOLS_SYNTH_MATERIAL_H_

#include <Eigen/Core>
#include <array>
#include <cstdint>

#include "tools/synth/shapes.h"

namespace kestrel::synth {

enum class Pattern : uint8_t {
  kPlaster,     // colours[0] with noise
  kBrick,       // bricks scale_u x scale_v in colours[0], mortar colours[1]
  kBands,       // horizontal bands of height scale_v: colours[0], colours[1]
  kMosaic,      // cells scale_u x scale_v, each one of colours[0..3]
  kPanels,      // glass curtain wall: panels scale_u x scale_v of colours[0], mullions colours[1]
  kGravel,      // flat roofs: fine noise between colours[0] and colours[1]
  kRoofTiles,   // rows of tiles scale_u x scale_v up the slope
  kMetalSeams,  // standing seams every scale_u, colours[1]
  kFoliage,     // leaves: noise between colours[0] and colours[1]
};

// A grid of windows over the wall: one per period_u along the face and one per floor of
// height period_v, each fill_u x fill_v of its cell; a shop floor of height shop_height
// (0: none) with wide windows and a band of shop_band at its top.
struct Windows {
  float period_u = 0.0f;  // 0: no windows
  float period_v = 3.2f;
  float fill_u = 0.5f;
  float fill_v = 0.5f;
  Eigen::Vector3f glass = Eigen::Vector3f::Constant(0.05f);
  Eigen::Vector3f lit = Eigen::Vector3f(0.8f, 0.65f, 0.35f);
  float lit_share = 0.1f;
  float shop_height = 0.0f;
  Eigen::Vector3f shop_band = Eigen::Vector3f(0.5f, 0.1f, 0.1f);
};

// Colours are linear (tools/synth/pattern.h: SrgbToLinear).
struct Material {
  Pattern pattern = Pattern::kPlaster;
  std::array<Eigen::Vector3f, 4> colours = {Eigen::Vector3f::Constant(0.5f), Eigen::Vector3f::Constant(0.3f),
                                            Eigen::Vector3f::Constant(0.4f), Eigen::Vector3f::Constant(0.2f)};
  float scale_u = 1.0f;     // pattern period along u (m)
  float scale_v = 1.0f;     // pattern period along v (m)
  float roughness = 0.15f;  // contrast of the noise
  uint32_t seed = 0;
  Windows windows;
};

// The albedo (linear RGB) of `material` at `hit`, seen through a footprint of `footprint` metres.
Eigen::Vector3f Albedo(const Material& material, const SurfaceHit& hit, float footprint);

}  // namespace kestrel::synth

#endif  // KESTREL_TOOLS_SYNTH_MATERIAL_H_
