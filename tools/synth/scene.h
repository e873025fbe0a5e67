// A synthetic scene: the ground plane with its layout, shapes with materials, and the sky and
// sun that light them. Built once (Build), then queried from any number of threads.
#ifndef KESTREL_TOOLS_SYNTH_SCENE_H_
#define KESTREL_TOOLS_SYNTH_SCENE_H_

#include <Eigen/Core>
#include <cstdint>
#include <vector>

#include "tools/synth/bvh.h"
#include "tools/synth/ground.h"
#include "tools/synth/material.h"
#include "tools/synth/shapes.h"

namespace kestrel::synth {

// The material index a ground hit reports.
constexpr int kGroundMaterial = -1;

struct Environment {
  Eigen::Vector3f sun_direction = Eigen::Vector3f(0.4f, 0.3f, 0.866f).normalized();  // towards the sun
  Eigen::Vector3f sun_radiance = Eigen::Vector3f(2.0f, 1.9f, 1.75f);                 // linear
  Eigen::Vector3f sky_zenith = Eigen::Vector3f(0.08f, 0.2f, 0.55f);
  Eigen::Vector3f sky_horizon = Eigen::Vector3f(0.55f, 0.65f, 0.8f);
  Eigen::Vector3f sky_ambient = Eigen::Vector3f(0.3f, 0.36f, 0.46f);    // light from the sky dome
  Eigen::Vector3f ground_bounce = Eigen::Vector3f(0.12f, 0.12f, 0.1f);  // light from below
  float visibility = 2500.0f;  // haze: the share of a surface's colour left at distance t is exp(-t / visibility)
  float cloud_cover = 0.35f;   // 0 clear .. 1 overcast
  float cloud_height = 1200.0f;
  uint32_t cloud_seed = 0;
};

class Scene {
 public:
  int AddMaterial(const Material& material);
  void AddShape(const Shape& shape);
  // Builds the acceleration structure; call after the last AddShape and before any query.
  void Build();

  // The nearest hit of the ground and the shapes before t_max.
  bool Intersect(const Ray& ray, float t_max, SurfaceHit* hit) const;
  // Whether any shape (the ground excluded: it cannot shadow anything above it) lies on the
  // ray before t_max.
  bool Occluded(const Ray& ray, float t_max) const;

  const Material& material(int index) const { return materials_[index]; }
  const std::vector<Shape>& shapes() const { return shapes_; }

  GroundLayout ground;
  Environment environment;

 private:
  std::vector<Material> materials_;
  std::vector<Shape> shapes_;
  Bvh bvh_;
  bool built_ = false;
};

}  // namespace kestrel::synth

#endif  // KESTREL_TOOLS_SYNTH_SCENE_H_
