// Max and average pooling against pools written here in doubles: PyTorch's output size
// (floor or ceil mode), windows clipped to the input, the mean rounded half away from zero.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <vector>

#include "kernel_test_support.h"
#include "kestrel/kernels/reference.h"
#include "kestrel/output_shapes.h"

namespace kestrel::kernels {
namespace {

using testing::Random;
using testing::StridedTensor;

struct PoolCase {
  int32_t in_h, in_w, channels, filter_h, filter_w, stride_h, stride_w, pad_top, pad_bottom, pad_left, pad_right;
  bool ceil_mode;
};

enum class Kind { kMax, kAverage };

// Returns the number of output windows that were clipped by the input's edge.
int CheckPool(const PoolCase& c, Kind kind, Random& random) {
  const auto out_h =
      static_cast<int32_t>(PoolOutputSize(c.in_h, c.filter_h, c.stride_h, c.pad_top, c.pad_bottom, c.ceil_mode));
  const auto out_w =
      static_cast<int32_t>(PoolOutputSize(c.in_w, c.filter_w, c.stride_w, c.pad_left, c.pad_right, c.ceil_mode));
  StridedTensor input = testing::RandomLayoutTensor(c.in_h, c.in_w, c.channels, random);
  StridedTensor output = testing::RandomLayoutTensor(out_h, out_w, c.channels, random);
  Pool2DParams params;
  params.filter_h = c.filter_h;
  params.filter_w = c.filter_w;
  params.stride_h = c.stride_h;
  params.stride_w = c.stride_w;
  params.pad_top = c.pad_top;
  params.pad_left = c.pad_left;
  const std::vector<int8_t> output_before = output.storage();
  (kind == Kind::kMax ? ReferenceKernels().max_pool2d : ReferenceKernels().average_pool2d)(params, input.ConstView(),
                                                                                           output.View());

  int clipped = 0;
  for (int32_t oy = 0; oy < out_h; ++oy) {
    for (int32_t ox = 0; ox < out_w; ++ox) {
      const int32_t y0 = std::max(0, oy * c.stride_h - c.pad_top);
      const int32_t y1 = std::min(c.in_h, oy * c.stride_h - c.pad_top + c.filter_h);
      const int32_t x0 = std::max(0, ox * c.stride_w - c.pad_left);
      const int32_t x1 = std::min(c.in_w, ox * c.stride_w - c.pad_left + c.filter_w);
      EXPECT_TRUE(y0 < y1 && x0 < x1) << "the case has an empty window";
      if ((y1 - y0) * (x1 - x0) < c.filter_h * c.filter_w) ++clipped;
      for (int32_t ch = 0; ch < c.channels; ++ch) {
        double sum = 0;
        double largest = -1e9;
        for (int32_t y = y0; y < y1; ++y) {
          for (int32_t x = x0; x < x1; ++x) {
            sum += input.at(y, x, ch);
            largest = std::max(largest, double(input.at(y, x, ch)));
          }
        }
        // std::round rounds half away from zero; sum / count is exact at every tie.
        const double expected = kind == Kind::kMax ? largest : std::round(sum / ((y1 - y0) * (x1 - x0)));
        if (output.at(oy, ox, ch) != expected) {
          ADD_FAILURE() << "at (" << oy << ", " << ox << ", " << ch << "): " << int(output.at(oy, ox, ch))
                        << " != " << expected;
          return -1;
        }
      }
    }
  }
  EXPECT_EQ(testing::BytesChangedOutsideView(output, output_before), 0u) << "wrote outside the output view";
  return clipped;
}

PoolCase RandomCase(Random& random) {
  PoolCase c;
  c.filter_h = random.Int(1, 6);
  c.filter_w = random.Chance(0.7) ? c.filter_h : random.Int(1, 6);
  c.stride_h = random.Int(1, 3);
  c.stride_w = random.Chance(0.7) ? c.stride_h : random.Int(1, 3);
  // PyTorch's rule: padding at most half the filter, so every window holds an input.
  c.pad_top = random.Int(0, c.filter_h / 2);
  c.pad_bottom = random.Int(0, c.filter_h / 2);
  c.pad_left = random.Int(0, c.filter_w / 2);
  c.pad_right = random.Int(0, c.filter_w / 2);
  c.in_h = random.Int(std::max(1, c.filter_h - c.pad_top - c.pad_bottom), 14);
  c.in_w = random.Int(std::max(1, c.filter_w - c.pad_left - c.pad_right), 14);
  c.channels = random.Int(1, 11);
  c.ceil_mode = random.Chance(0.5);
  return c;
}

TEST(Pool2D, MaxOnRandomShapesWithCeilModeEdges) {
  Random random(31);
  int clipped = 0;
  for (int n = 0; n < 400; ++n) {
    const int result = CheckPool(RandomCase(random), Kind::kMax, random);
    ASSERT_GE(result, 0) << "case " << n;
    clipped += result;
  }
  EXPECT_GT(clipped, 400);  // edge windows, clipped by padding or by ceil mode, are exercised
}

TEST(Pool2D, AverageOnRandomShapesWithCeilModeEdges) {
  Random random(37);
  int clipped = 0;
  for (int n = 0; n < 400; ++n) {
    const int result = CheckPool(RandomCase(random), Kind::kAverage, random);
    ASSERT_GE(result, 0) << "case " << n;
    clipped += result;
  }
  EXPECT_GT(clipped, 400);
}

TEST(Pool2D, GoogLeNetPools) {
  Random random(41);
  // 3x3 stride 2 ceil mode (112 -> 56: the last window holds 2 rows), 3x3 stride 1 pad 1 (the
  // inception pool branch), the 7x7 global average, and ceil mode on an odd size.
  const PoolCase cases[] = {
      {112, 112, 4, 3, 3, 2, 2, 0, 0, 0, 0, true},
      {14, 14, 5, 3, 3, 1, 1, 1, 1, 1, 1, false},
      {7, 7, 16, 7, 7, 1, 1, 0, 0, 0, 0, false},
      {13, 9, 3, 3, 3, 2, 2, 0, 0, 0, 0, true},
  };
  for (const PoolCase& c : cases) {
    EXPECT_GE(CheckPool(c, Kind::kMax, random), 0);
    EXPECT_GE(CheckPool(c, Kind::kAverage, random), 0);
  }
  EXPECT_EQ(PoolOutputSize(112, 3, 2, 0, 0, true), 56);
  EXPECT_EQ(PoolOutputSize(112, 3, 2, 0, 0, false), 55);
}

TEST(Pool2D, AverageTiesRoundAwayFromZero) {
  // Two-element windows: the mean is a tie whenever the sum is odd.
  const int8_t values[] = {1, 2, -1, -2, 127, 126, -128, -127, 0, -1, 0, 1};
  const int8_t expected[] = {2, -2, 127, -128, -1, 1};
  int8_t out[6] = {};
  Pool2DParams params;
  params.filter_w = 2;
  params.stride_w = 2;
  ReferenceKernels().average_pool2d(params, ConstInt8View{values, 1, 12, 1, 1}, Int8View{out, 1, 6, 1, 1});
  for (int i = 0; i < 6; ++i) EXPECT_EQ(out[i], expected[i]) << "window " << i;
  // Three elements: 1/3 and 2/3 are not ties.
  const int8_t thirds[] = {1, 0, 0, 1, 1, 0, -1, -1, 0};
  int8_t out3[3] = {};
  params.filter_w = 3;
  params.stride_w = 3;
  ReferenceKernels().average_pool2d(params, ConstInt8View{thirds, 1, 9, 1, 1}, Int8View{out3, 1, 3, 1, 1});
  EXPECT_EQ(out3[0], 0);
  EXPECT_EQ(out3[1], 1);
  EXPECT_EQ(out3[2], -1);
}

}  // namespace
}  // namespace kestrel::kernels
