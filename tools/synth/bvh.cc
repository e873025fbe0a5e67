#include "tools/synth/bvh.h"

#include <algorithm>
#include <numeric>

namespace kestrel::synth {

Bvh::Bvh(const std::vector<Aabb>& item_bounds) {
  items_.resize(item_bounds.size());
  std::iota(items_.begin(), items_.end(), 0);
  if (items_.empty()) return;
  nodes_.reserve(2 * items_.size());
  nodes_.emplace_back();
  Build(item_bounds, 0, static_cast<int>(items_.size()), 0);
}

void Bvh::Build(const std::vector<Aabb>& bounds, int begin, int end, int node) {
  Aabb box, centres;
  for (int i = begin; i < end; ++i) {
    box.Extend(bounds[items_[i]]);
    centres.Extend(bounds[items_[i]].Centre());
  }
  nodes_[node].bounds = box;
  const int count = end - begin;
  const auto make_leaf = [&] {
    nodes_[node].first = begin;
    nodes_[node].count = count;
  };
  if (count <= 2) return make_leaf();

  // SAH: the expected cost of a split is A(left) N(left) + A(right) N(right) (the chance of a ray
  // through the node entering a child is proportional to its surface area); a leaf costs A N.
  const auto bin_of = [&](int item, int axis) {
    const float extent = centres.hi[axis] - centres.lo[axis];
    const int bin = static_cast<int>(kBins * (bounds[item].Centre()[axis] - centres.lo[axis]) / extent);
    return std::min(bin, kBins - 1);
  };
  float best_cost = kInfinity;
  int best_axis = -1, best_split = 0;
  for (int axis = 0; axis < 3; ++axis) {
    if (!(centres.hi[axis] > centres.lo[axis])) continue;
    Aabb bin_bounds[kBins];
    int bin_counts[kBins] = {};
    for (int i = begin; i < end; ++i) {
      const int bin = bin_of(items_[i], axis);
      bin_bounds[bin].Extend(bounds[items_[i]]);
      ++bin_counts[bin];
    }
    float right_area[kBins];
    int right_count[kBins];
    Aabb right;
    int n = 0;
    for (int b = kBins - 1; b > 0; --b) {
      right.Extend(bin_bounds[b]);
      n += bin_counts[b];
      right_area[b] = right.SurfaceArea();
      right_count[b] = n;
    }
    Aabb left;
    int m = 0;
    for (int split = 1; split < kBins; ++split) {  // bins [0, split) go left
      left.Extend(bin_bounds[split - 1]);
      m += bin_counts[split - 1];
      if (m == 0 || right_count[split] == 0) continue;
      const float cost = left.SurfaceArea() * m + right_area[split] * right_count[split];
      if (cost < best_cost) {
        best_cost = cost;
        best_axis = axis;
        best_split = split;
      }
    }
  }
  if (count <= kLeafSize && (best_axis < 0 || best_cost >= box.SurfaceArea() * count)) return make_leaf();
  int middle = begin + count / 2;  // when all centres coincide: halve the list
  if (best_axis >= 0) {
    middle = static_cast<int>(std::stable_partition(items_.begin() + begin, items_.begin() + end,
                                                    [&](int item) { return bin_of(item, best_axis) < best_split; }) -
                              items_.begin());
  }
  // The two children sit next to each other.
  const int left = static_cast<int>(nodes_.size());
  nodes_.emplace_back();
  nodes_.emplace_back();
  nodes_[node].first = left;
  nodes_[node].count = 0;
  Build(bounds, begin, middle, left);
  Build(bounds, middle, end, left + 1);
}

}  // namespace kestrel::synth
