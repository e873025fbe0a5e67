#include "tools/synth/shapes.h"

#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace kestrel::synth {
namespace {

using Eigen::Vector2f;
using Eigen::Vector3f;

// Axes of a yawed footprint: `along` the length, `across` the width, both horizontal.
struct FootprintFrame {
  FootprintFrame(const Vector2f& c, float yaw)
      : centre(c.x(), c.y(), 0.0f),
        along(std::cos(yaw), std::sin(yaw), 0.0f),
        across(-std::sin(yaw), std::cos(yaw), 0.0f) {}
  Vector3f At(float a, float b, float z) const { return centre + a * along + b * across + Vector3f(0, 0, z); }
  Vector3f centre;
  Vector3f along;
  Vector3f across;
};

// The face of a roof slope rising `rise` over the horizontal run `run` away from `outward`.
Vector3f SlopeNormal(const Vector3f& outward, float rise, float run) {
  return (rise * outward + run * Vector3f::UnitZ()).normalized();
}

}  // namespace

Ray::Ray(const Vector3f& from, const Vector3f& unit_direction)
    : origin(from),
      direction(unit_direction),
      inverse_direction(unit_direction.unaryExpr([](float d) { return 1.0f / (d == 0.0f ? 1e-30f : d); })) {}

void Aabb::Extend(const Vector3f& p) {
  lo = lo.cwiseMin(p);
  hi = hi.cwiseMax(p);
}

void Aabb::Extend(const Aabb& box) {
  lo = lo.cwiseMin(box.lo);
  hi = hi.cwiseMax(box.hi);
}

bool Aabb::Contains(const Vector3f& p) const {
  return (p.array() >= lo.array()).all() && (p.array() <= hi.array()).all();
}

Aabb Aabb::Expanded(float margin) const {
  Aabb box;
  box.lo = lo - Vector3f::Constant(margin);
  box.hi = hi + Vector3f::Constant(margin);
  return box;
}

float Aabb::SurfaceArea() const {
  const Vector3f d = (hi - lo).cwiseMax(0.0f);
  return 2.0f * (d.x() * d.y() + d.y() * d.z() + d.z() * d.x());
}

ConvexPolyhedron::ConvexPolyhedron(const std::vector<Plane>& planes, const std::vector<Vector3f>& vertices,
                                   int wall_material, int top_material, const Vector3f& horizontal_axis) {
  if (planes.size() > static_cast<size_t>(kMaxFaces) || planes.size() < 4) {
    throw std::invalid_argument("ConvexPolyhedron: " + std::to_string(planes.size()) + " planes (4 to " +
                                std::to_string(kMaxFaces) + " allowed)");
  }
  for (const Vector3f& v : vertices) bounds_.Extend(v);
  for (const Plane& plane : planes) {
    Face& face = faces_[face_count_++];
    face.normal = plane.normal.normalized();
    face.offset = face.normal.dot(plane.point);
    face.material = face.normal.z() > 0.5f ? top_material : wall_material;
    // Seen from outside (looking along -n) with z up, "right" is (-n) x z = z x n.
    const Vector3f right = Vector3f::UnitZ().cross(face.normal);
    face.tangent = right.norm() > 1e-3f ? right.normalized() : horizontal_axis.normalized();
    face.bitangent = face.normal.cross(face.tangent);
    float u_min = kInfinity, u_max = -kInfinity, v_min = kInfinity, v_max = -kInfinity;
    const float tolerance = 1e-3f * (1.0f + bounds_.hi.cwiseAbs().maxCoeff() + bounds_.lo.cwiseAbs().maxCoeff());
    for (const Vector3f& v : vertices) {
      if (std::abs(face.normal.dot(v) - face.offset) > tolerance) continue;
      u_min = std::min(u_min, face.tangent.dot(v));
      u_max = std::max(u_max, face.tangent.dot(v));
      v_min = std::min(v_min, face.bitangent.dot(v));
      v_max = std::max(v_max, face.bitangent.dot(v));
    }
    if (u_min > u_max) throw std::invalid_argument("ConvexPolyhedron: a plane touches none of the vertices");
    face.u_min = u_min;
    face.v_min = v_min;
    face.size = Eigen::Vector2f(u_max - u_min, v_max - v_min);
  }
}

bool ConvexPolyhedron::Intersect(const Ray& ray, float t_max, SurfaceHit* hit) const {
  // Clip the ray against each half-space n . x <= offset: entering planes raise t_near,
  // leaving planes lower t_far; the face that set t_near is the one hit.
  float t_near = -kInfinity;
  float t_far = t_max;
  int near_face = -1;
  for (int i = 0; i < face_count_; ++i) {
    const Face& face = faces_[i];
    const float denom = face.normal.dot(ray.direction);
    const float inside = face.offset - face.normal.dot(ray.origin);  // > 0: origin behind the plane
    if (denom == 0.0f) {
      if (inside < 0.0f) return false;
      continue;
    }
    const float t = inside / denom;
    if (denom < 0.0f) {
      if (t > t_near) {
        t_near = t;
        near_face = i;
      }
    } else if (t < t_far) {
      t_far = t;
    }
    if (t_near > t_far) return false;
  }
  if (near_face < 0 || t_near < kMinHitDistance || t_near >= t_max) return false;
  const Face& face = faces_[near_face];
  const Vector3f p = ray.origin + t_near * ray.direction;
  hit->t = t_near;
  hit->normal = face.normal;
  hit->uv = Eigen::Vector2f(face.tangent.dot(p) - face.u_min, face.bitangent.dot(p) - face.v_min);
  hit->face_size = face.size;
  hit->material = face.material;
  hit->face = near_face;
  return true;
}

ConvexPolyhedron MakeBox(const Vector2f& centre, float yaw, float length, float width, float base_z, float height,
                         int wall_material, int top_material) {
  const FootprintFrame f(centre, yaw);
  const float a = 0.5f * length, b = 0.5f * width, top = base_z + height;
  std::vector<Vector3f> vertices;
  for (float z : {base_z, top}) {
    for (float sa : {-a, a}) {
      for (float sb : {-b, b}) vertices.push_back(f.At(sa, sb, z));
    }
  }
  const std::vector<Plane> planes = {
      {f.along, f.At(a, 0, base_z)},    {-f.along, f.At(-a, 0, base_z)},      {f.across, f.At(0, b, base_z)},
      {-f.across, f.At(0, -b, base_z)}, {Vector3f::UnitZ(), f.At(0, 0, top)}, {-Vector3f::UnitZ(), f.At(0, 0, base_z)},
  };
  return ConvexPolyhedron(planes, vertices, wall_material, top_material, f.along);
}

ConvexPolyhedron MakeGableRoof(const Vector2f& centre, float yaw, float length, float width, float base_z, float rise,
                               int wall_material, int roof_material) {
  const FootprintFrame f(centre, yaw);
  const float a = 0.5f * length, b = 0.5f * width, ridge = base_z + rise;
  const std::vector<Vector3f> vertices = {f.At(-a, -b, base_z), f.At(a, -b, base_z), f.At(-a, b, base_z),
                                          f.At(a, b, base_z),   f.At(-a, 0, ridge),  f.At(a, 0, ridge)};
  const std::vector<Plane> planes = {
      {SlopeNormal(f.across, rise, b), f.At(0, b, base_z)},
      {SlopeNormal(-f.across, rise, b), f.At(0, -b, base_z)},
      {f.along, f.At(a, 0, base_z)},
      {-f.along, f.At(-a, 0, base_z)},
      {-Vector3f::UnitZ(), f.At(0, 0, base_z)},
  };
  return ConvexPolyhedron(planes, vertices, wall_material, roof_material, f.along);
}

ConvexPolyhedron MakeHipRoof(const Vector2f& centre, float yaw, float length, float width, float base_z, float rise,
                             int roof_material) {
  if (length < width) {
    throw std::invalid_argument("MakeHipRoof: length " + std::to_string(length) + " < width " + std::to_string(width));
  }
  const FootprintFrame f(centre, yaw);
  const float a = 0.5f * length, b = 0.5f * width, ridge_a = a - b, ridge = base_z + rise;
  const std::vector<Vector3f> vertices = {f.At(-a, -b, base_z), f.At(a, -b, base_z),      f.At(-a, b, base_z),
                                          f.At(a, b, base_z),   f.At(-ridge_a, 0, ridge), f.At(ridge_a, 0, ridge)};
  const std::vector<Plane> planes = {
      {SlopeNormal(f.across, rise, b), f.At(0, b, base_z)},
      {SlopeNormal(-f.across, rise, b), f.At(0, -b, base_z)},
      {SlopeNormal(f.along, rise, b), f.At(a, 0, base_z)},
      {SlopeNormal(-f.along, rise, b), f.At(-a, 0, base_z)},
      {-Vector3f::UnitZ(), f.At(0, 0, base_z)},
  };
  return ConvexPolyhedron(planes, vertices, roof_material, roof_material, f.along);
}

ConvexPolyhedron MakeSpire(const Vector2f& centre, float radius, int sides, float base_z, float rise,
                           int roof_material) {
  if (sides < 3 || sides + 1 > ConvexPolyhedron::kMaxFaces) {
    throw std::invalid_argument("MakeSpire: " + std::to_string(sides) + " sides");
  }
  const Vector3f c(centre.x(), centre.y(), base_z);
  const float apothem = radius * std::cos(static_cast<float>(M_PI) / static_cast<float>(sides));
  std::vector<Vector3f> vertices = {c + Vector3f(0, 0, rise)};
  std::vector<Plane> planes = {{-Vector3f::UnitZ(), c}};
  for (int i = 0; i < sides; ++i) {
    const float corner = 2.0f * static_cast<float>(M_PI) * static_cast<float>(i) / static_cast<float>(sides);
    const float middle = corner + static_cast<float>(M_PI) / static_cast<float>(sides);
    vertices.push_back(c + radius * Vector3f(std::cos(corner), std::sin(corner), 0));
    const Vector3f outward(std::cos(middle), std::sin(middle), 0);
    planes.push_back({SlopeNormal(outward, rise, apothem), c + apothem * outward});
  }
  return ConvexPolyhedron(planes, vertices, roof_material, roof_material);
}

VerticalCylinder::VerticalCylinder(const Vector2f& centre, float radius, float base_z, float top_z, int wall_material,
                                   int top_material)
    : centre_(centre),
      radius_(radius),
      base_z_(base_z),
      top_z_(top_z),
      wall_material_(wall_material),
      top_material_(top_material) {}

bool VerticalCylinder::Intersect(const Ray& ray, float t_max, SurfaceHit* hit) const {
  float best = t_max;
  bool found = false;
  // Side: solve |o_xy + t d_xy - c|^2 = r^2 around the closest approach t_mid, which keeps the
  // discriminant accurate for far rays (no cancellation of two large squares).
  const Vector2f o(ray.origin.x() - centre_.x(), ray.origin.y() - centre_.y());
  const Vector2f d(ray.direction.x(), ray.direction.y());
  const float dd = d.squaredNorm();
  if (dd > 1e-12f) {
    const float t_mid = -o.dot(d) / dd;
    const float h2 = (o + t_mid * d).squaredNorm();
    const float r2 = radius_ * radius_;
    if (h2 <= r2) {
      const float t = t_mid - std::sqrt((r2 - h2) / dd);
      const float z = ray.origin.z() + t * ray.direction.z();
      if (t >= kMinHitDistance && t < best && z >= base_z_ && z <= top_z_) {
        const Vector2f p = o + t * d;
        best = t;
        found = true;
        hit->normal = Vector3f(p.x(), p.y(), 0.0f) / radius_;
        hit->uv = Eigen::Vector2f((std::atan2(p.y(), p.x()) + static_cast<float>(M_PI)) * radius_, z - base_z_);
        hit->face_size = Vector2f(2.0f * static_cast<float>(M_PI) * radius_, top_z_ - base_z_);
        hit->material = wall_material_;
        hit->face = 0;
      }
    }
  }
  // Caps: the top seen from above, the bottom from below.
  for (const bool top : {true, false}) {
    const float z_cap = top ? top_z_ : base_z_;
    if (ray.direction.z() == 0.0f || (top ? ray.origin.z() <= z_cap : ray.origin.z() >= z_cap)) continue;
    const float t = (z_cap - ray.origin.z()) / ray.direction.z();
    if (t < kMinHitDistance || t >= best) continue;
    const Vector2f p = o + t * d;
    if (p.squaredNorm() > radius_ * radius_) continue;
    best = t;
    found = true;
    hit->normal = top ? Vector3f::UnitZ() : Vector3f(-Vector3f::UnitZ());
    hit->uv = p + Vector2f::Constant(radius_);
    hit->face_size = Vector2f::Constant(2.0f * radius_);
    hit->material = top ? top_material_ : wall_material_;
    hit->face = top ? 1 : 2;
  }
  if (found) hit->t = best;
  return found;
}

Aabb VerticalCylinder::bounds() const {
  Aabb box;
  box.Extend(Vector3f(centre_.x() - radius_, centre_.y() - radius_, base_z_));
  box.Extend(Vector3f(centre_.x() + radius_, centre_.y() + radius_, top_z_));
  return box;
}

Sphere::Sphere(const Vector3f& centre, float radius, int material)
    : centre_(centre), radius_(radius), material_(material) {}

bool Sphere::Intersect(const Ray& ray, float t_max, SurfaceHit* hit) const {
  const Vector3f to_centre = centre_ - ray.origin;
  const float t_mid = to_centre.dot(ray.direction);
  const float h2 = (ray.origin + t_mid * ray.direction - centre_).squaredNorm();
  const float r2 = radius_ * radius_;
  if (h2 > r2) return false;
  const float t = t_mid - std::sqrt(r2 - h2);
  if (t < kMinHitDistance || t >= t_max) return false;
  const Vector3f n = (ray.origin + t * ray.direction - centre_) / radius_;
  hit->t = t;
  hit->normal = n;
  hit->uv = Eigen::Vector2f((std::atan2(n.y(), n.x()) + static_cast<float>(M_PI)) * radius_,
                            (std::asin(std::clamp(n.z(), -1.0f, 1.0f)) + 0.5f * static_cast<float>(M_PI)) * radius_);
  hit->face_size = Eigen::Vector2f(2.0f * static_cast<float>(M_PI) * radius_, static_cast<float>(M_PI) * radius_);
  hit->material = material_;
  hit->face = 0;
  return true;
}

Aabb Sphere::bounds() const {
  Aabb box;
  box.Extend(centre_ - Vector3f::Constant(radius_));
  box.Extend(centre_ + Vector3f::Constant(radius_));
  return box;
}

Aabb Bounds(const Shape& shape) {
  return std::visit([](const auto& s) { return Aabb(s.bounds()); }, shape);
}

bool Intersect(const Shape& shape, const Ray& ray, float t_max, SurfaceHit* hit) {
  return std::visit([&](const auto& s) { return s.Intersect(ray, t_max, hit); }, shape);
}

}  // namespace kestrel::synth
