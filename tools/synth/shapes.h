// The primitives a synthetic scene is made of, with exact ray intersections: convex polyhedra
// (boxes, gable and hip roofs, pyramids, cone-like spires: each the intersection of half-spaces),
// vertical cylinders and spheres. World frame: x east, y north, z up, metres; the ground is z = 0.
//
// Rays start outside every shape (cameras are kept out of buildings), so a ray that starts
// inside a shape does not hit it.
#ifndef KESTREL_TOOLS_SYNTH_SHAPES_H_
#define KESTREL_TOOLS_SYNTH_SHAPES_H_

#include <Eigen/Core>
#include <algorithm>
#include <array>
#include <limits>
#include <variant>
#include <vector>

namespace kestrel::synth {

constexpr float kInfinity = std::numeric_limits<float>::infinity();
// Hits closer than this to the ray origin are ignored (shadow rays start on a surface).
constexpr float kMinHitDistance = 1e-3f;

struct Ray {
  Ray(const Eigen::Vector3f& from, const Eigen::Vector3f& unit_direction);
  Eigen::Vector3f origin;
  Eigen::Vector3f direction;  // unit length
  // 1 / direction per axis, with 0 taken as 1e-30: finite, so the slab test never meets
  // 0 * inf = NaN (a ray parallel to a slab whose plane holds its origin).
  Eigen::Vector3f inverse_direction;
};

struct Aabb {
  Eigen::Vector3f lo = Eigen::Vector3f::Constant(kInfinity);
  Eigen::Vector3f hi = Eigen::Vector3f::Constant(-kInfinity);

  void Extend(const Eigen::Vector3f& p);
  void Extend(const Aabb& box);
  Eigen::Vector3f Centre() const { return 0.5f * (lo + hi); }
  bool Contains(const Eigen::Vector3f& p) const;
  Aabb Expanded(float margin) const;
  float SurfaceArea() const;
  // Where the ray enters the box (0 when it starts inside), or kInfinity when it misses the box
  // within [0, t_max]. Slab method.
  float Entry(const Ray& ray, float t_max) const {
    const Eigen::Array3f t0 = (lo - ray.origin).array() * ray.inverse_direction.array();
    const Eigen::Array3f t1 = (hi - ray.origin).array() * ray.inverse_direction.array();
    const float t_near = std::max(t0.min(t1).maxCoeff(), 0.0f);
    const float t_far = std::min(t0.max(t1).minCoeff(), t_max);
    return t_near <= t_far ? t_near : kInfinity;
  }
};

// What a ray hit, with the surface coordinates the textures are evaluated at.
struct SurfaceHit {
  float t = kInfinity;
  Eigen::Vector3f normal = Eigen::Vector3f::UnitZ();  // unit, outward
  // u runs to the right along the face as seen from outside, v up the face (along the slope
  // for a roof), both in metres from the face's lower left; face_size is the face's extent in u, v.
  Eigen::Vector2f uv = Eigen::Vector2f::Zero();
  Eigen::Vector2f face_size = Eigen::Vector2f::Zero();
  int material = 0;
  int face = 0;  // which face of its shape: textures vary per face
};

// A plane through `point` with outward unit `normal`.
struct Plane {
  Eigen::Vector3f normal;
  Eigen::Vector3f point;
};

class ConvexPolyhedron {
 public:
  static constexpr int kMaxFaces = 16;

  // The intersection of the half-spaces behind `planes`; `vertices` are its corners (they give
  // the bounds and each face's texture frame). Faces facing up (n_z > 0.5) get `top_material`,
  // the others `wall_material`. Horizontal faces take their u axis from `horizontal_axis`.
  ConvexPolyhedron(const std::vector<Plane>& planes, const std::vector<Eigen::Vector3f>& vertices, int wall_material,
                   int top_material, const Eigen::Vector3f& horizontal_axis = Eigen::Vector3f::UnitX());

  bool Intersect(const Ray& ray, float t_max, SurfaceHit* hit) const;
  const Aabb& bounds() const { return bounds_; }

 private:
  struct Face {
    Eigen::Vector3f normal;
    float offset;  // n . x = offset on the plane, < inside
    Eigen::Vector3f tangent;
    Eigen::Vector3f bitangent;
    float u_min;
    float v_min;
    Eigen::Vector2f size;
    int material;
  };
  std::array<Face, kMaxFaces> faces_;
  int face_count_ = 0;
  Aabb bounds_;
};

// Builders. A footprint is a rectangle `length` x `width` centred on `centre` whose length axis
// is at `yaw` radians from east (counter-clockwise seen from above), with its base at `base_z`.
ConvexPolyhedron MakeBox(const Eigen::Vector2f& centre, float yaw, float length, float width, float base_z,
                         float height, int wall_material, int top_material);
// A roof whose ridge runs along the length, `rise` above the eaves; gable ends are walls.
ConvexPolyhedron MakeGableRoof(const Eigen::Vector2f& centre, float yaw, float length, float width, float base_z,
                               float rise, int wall_material, int roof_material);
// Four slopes of equal pitch (rise over width / 2); length == width gives a pyramid.
ConvexPolyhedron MakeHipRoof(const Eigen::Vector2f& centre, float yaw, float length, float width, float base_z,
                             float rise, int roof_material);
// A regular `sides`-gon pyramid of circumradius `radius` (a cone for round towers).
ConvexPolyhedron MakeSpire(const Eigen::Vector2f& centre, float radius, int sides, float base_z, float rise,
                           int roof_material);

class VerticalCylinder {
 public:
  VerticalCylinder(const Eigen::Vector2f& centre, float radius, float base_z, float top_z, int wall_material,
                   int top_material);
  bool Intersect(const Ray& ray, float t_max, SurfaceHit* hit) const;
  Aabb bounds() const;

 private:
  Eigen::Vector2f centre_;
  float radius_;
  float base_z_;
  float top_z_;
  int wall_material_;
  int top_material_;
};

class Sphere {
 public:
  Sphere(const Eigen::Vector3f& centre, float radius, int material);
  bool Intersect(const Ray& ray, float t_max, SurfaceHit* hit) const;
  Aabb bounds() const;

 private:
  Eigen::Vector3f centre_;
  float radius_;
  int material_;
};

using Shape = std::variant<ConvexPolyhedron, VerticalCylinder, Sphere>;
Aabb Bounds(const Shape& shape);
bool Intersect(const Shape& shape, const Ray& ray, float t_max, SurfaceHit* hit);

}  // namespace kestrel::synth

#endif  // KESTREL_TOOLS_SYNTH_SHAPES_H_
