#include "tools/synth/scene.h"

#include <stdexcept>

namespace kestrel::synth {

int Scene::AddMaterial(const Material& material) {
  materials_.push_back(material);
  return static_cast<int>(materials_.size()) - 1;
}

void Scene::AddShape(const Shape& shape) {
  if (built_) throw std::logic_error("Scene::AddShape after Build");
  shapes_.push_back(shape);
}

void Scene::Build() {
  std::vector<Aabb> bounds;
  bounds.reserve(shapes_.size());
  for (const Shape& shape : shapes_) bounds.push_back(Bounds(shape));
  bvh_ = Bvh(bounds);
  built_ = true;
}

bool Scene::Intersect(const Ray& ray, float t_max, SurfaceHit* hit) const {
  bool found = false;
  if (ray.direction.z() < 0.0f && ray.origin.z() > 0.0f) {
    const float t = -ray.origin.z() / ray.direction.z();
    if (t < t_max) {
      t_max = t;
      found = true;
      const Eigen::Vector3f p = ray.origin + t * ray.direction;
      hit->t = t;
      hit->normal = Eigen::Vector3f::UnitZ();
      hit->uv = Eigen::Vector2f(p.x(), p.y());
      hit->face_size = Eigen::Vector2f::Zero();
      hit->material = kGroundMaterial;
      hit->face = 0;
    }
  }
  bvh_.Traverse(ray, t_max, [&](int item, float t) {
    if (synth::Intersect(shapes_[item], ray, t, hit)) {
      found = true;
      return hit->t;
    }
    return t;
  });
  return found;
}

bool Scene::Occluded(const Ray& ray, float t_max) const {
  bool occluded = false;
  SurfaceHit ignored;
  bvh_.Traverse(ray, t_max, [&](int item, float t) {
    if (synth::Intersect(shapes_[item], ray, t, &ignored)) {
      occluded = true;
      return -1.0f;
    }
    return t;
  });
  return occluded;
}

}  // namespace kestrel::synth
