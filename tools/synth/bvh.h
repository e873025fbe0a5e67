// A bounding volume hierarchy over the scene's shapes: binary, built top-down with the surface
// area heuristic over binned centroids (the scene mixes kilometre-sized hills with 4 m cars, which
// a median split would put in the same boxes), at most kLeafSize shapes per leaf. Deterministic:
// the same bounds give the same tree on any platform.
#ifndef KESTREL_TOOLS_SYNTH_BVH_H_
#define KESTREL_TOOLS_SYNTH_BVH_H_

#include <cstdint>
#include <vector>

#include "tools/synth/shapes.h"

namespace kestrel::synth {

class Bvh {
 public:
  static constexpr int kLeafSize = 4;
  static constexpr int kBins = 16;

  Bvh() = default;
  explicit Bvh(const std::vector<Aabb>& item_bounds);

  // Calls visit(item, t_max) for every item of each leaf the ray enters before t_max, nearer
  // leaves first. visit returns the new t_max (the hit distance, or t_max unchanged) and a
  // negative value to stop (any-hit queries).
  template <typename Visit>
  void Traverse(const Ray& ray, float t_max, Visit&& visit) const;

 private:
  struct Node {
    Aabb bounds;
    int32_t first = 0;  // leaf: first index into items_; inner: the left child (right is first + 1)
    int32_t count = 0;  // > 0: a leaf with this many items
  };
  // Fills node `node` with items_[begin, end).
  void Build(const std::vector<Aabb>& bounds, int begin, int end, int node);

  std::vector<Node> nodes_;
  std::vector<int32_t> items_;
};

template <typename Visit>
void Bvh::Traverse(const Ray& ray, float t_max, Visit&& visit) const {
  if (nodes_.empty()) return;
  struct Pending {
    int32_t node;
    float entry;
  };
  Pending stack[64];
  int depth = 0;
  const float root_entry = nodes_[0].bounds.Entry(ray, t_max);
  if (root_entry == kInfinity) return;
  stack[depth++] = {0, root_entry};
  while (depth > 0) {
    const Pending pending = stack[--depth];
    if (pending.entry > t_max) continue;
    const Node& node = nodes_[pending.node];
    if (node.count > 0) {
      for (int i = node.first; i < node.first + node.count; ++i) {
        t_max = visit(items_[i], t_max);
        if (t_max < 0.0f) return;
      }
      continue;
    }
    const float left = nodes_[node.first].bounds.Entry(ray, t_max);
    const float right = nodes_[node.first + 1].bounds.Entry(ray, t_max);
    // Push the farther child first so the nearer one is taken next.
    const bool left_first = left <= right;
    const Pending near{left_first ? node.first : node.first + 1, left_first ? left : right};
    const Pending far{left_first ? node.first + 1 : node.first, left_first ? right : left};
    if (far.entry != kInfinity) stack[depth++] = far;
    if (near.entry != kInfinity) stack[depth++] = near;
  }
}

}  // namespace kestrel::synth

#endif  // KESTREL_TOOLS_SYNTH_BVH_H_
