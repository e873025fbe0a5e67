// Conv 2D against a convolution written here: int64 sums of the taps inside the input, then
// the requantization's definition (kernel_test_support.h).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <vector>

#include "kernel_test_support.h"
#include "kestrel/kernels/reference.h"
#include "kestrel/output_shapes.h"

namespace kestrel::kernels {
namespace {

using testing::Random;
using testing::RequantData;
using testing::StridedTensor;

struct ConvCase {
  int32_t in_h, in_w, in_c, out_c, kernel_h, kernel_w, stride_h, stride_w, pad_top, pad_bottom, pad_left, pad_right;
};

// Runs the kernel on one case and compares every output; returns how many outputs were not at
// a clamp bound (so the caller can check the cases exercise the requantization).
int64_t CheckConv(const ConvCase& c, Random& random, bool per_channel, bool relu) {
  const auto out_h = static_cast<int32_t>(ConvOutputSize(c.in_h, c.kernel_h, c.stride_h, c.pad_top, c.pad_bottom));
  const auto out_w = static_cast<int32_t>(ConvOutputSize(c.in_w, c.kernel_w, c.stride_w, c.pad_left, c.pad_right));
  StridedTensor input = testing::RandomLayoutTensor(c.in_h, c.in_w, c.in_c, random);
  StridedTensor output = testing::RandomLayoutTensor(out_h, out_w, c.out_c, random);
  const std::vector<int8_t> filter =
      random.Int8s(size_t(c.out_c) * size_t(c.kernel_h) * size_t(c.kernel_w) * size_t(c.in_c), -127, 127);
  const int32_t input_zero_point = random.Int(-128, 127);
  const int32_t taps = c.kernel_h * c.kernel_w * c.in_c;
  // Accumulator spread: sqrt(taps) * (std of int8 ~ 74) * (std of the weights ~ 73).
  const double acc_std = std::sqrt(double(taps)) * 74.0 * 73.0;
  const std::vector<int32_t> bias = random.Int32s(size_t(c.out_c), -int32_t(acc_std), int32_t(acc_std));

  RequantData requant;
  for (int32_t o = 0; o < (per_channel ? c.out_c : 1); ++o) {
    const testing::QuantizedMultiplier q = testing::QuantizeMultiplier(random.Real(20.0, 60.0) / acc_std);
    requant.multiplier.push_back(q.multiplier);
    requant.shift.push_back(q.shift);
  }
  requant.output_zero_point = random.Int(-20, 20);
  requant.output_min = relu ? requant.output_zero_point : -128;

  Conv2DParams params;
  params.stride_h = c.stride_h;
  params.stride_w = c.stride_w;
  params.pad_top = c.pad_top;
  params.pad_left = c.pad_left;
  params.input_zero_point = input_zero_point;
  params.requant = requant.View();
  const ConvFilter conv_filter{filter.data(), bias.data(), c.out_c, c.kernel_h, c.kernel_w, c.in_c};
  const std::vector<int8_t> input_before = input.storage();
  const std::vector<int8_t> output_before = output.storage();
  ReferenceKernels().conv2d(params, input.ConstView(), conv_filter, output.View());

  int64_t unclamped = 0;
  for (int32_t oy = 0; oy < out_h; ++oy) {
    for (int32_t ox = 0; ox < out_w; ++ox) {
      for (int32_t o = 0; o < c.out_c; ++o) {
        int64_t acc = bias[size_t(o)];
        for (int32_t ky = 0; ky < c.kernel_h; ++ky) {
          for (int32_t kx = 0; kx < c.kernel_w; ++kx) {
            const int32_t iy = oy * c.stride_h - c.pad_top + ky;
            const int32_t ix = ox * c.stride_w - c.pad_left + kx;
            if (iy < 0 || iy >= c.in_h || ix < 0 || ix >= c.in_w) continue;
            for (int32_t i = 0; i < c.in_c; ++i) {
              const size_t w =
                  ((size_t(o) * size_t(c.kernel_h) + size_t(ky)) * size_t(c.kernel_w) + size_t(kx)) * size_t(c.in_c) +
                  size_t(i);
              acc += (int64_t{input.at(iy, ix, i)} - input_zero_point) * filter[w];
            }
          }
        }
        const int32_t expected = requant.Apply(acc, size_t(o));
        if (expected != requant.output_min && expected != requant.output_max) ++unclamped;
        EXPECT_EQ(output.at(oy, ox, o), expected) << "at (" << oy << ", " << ox << ", " << o << ")";
        if (output.at(oy, ox, o) != expected) return -1;
      }
    }
  }
  EXPECT_EQ(input.storage(), input_before) << "the input was modified";
  EXPECT_EQ(testing::BytesChangedOutsideView(output, output_before), 0u) << "wrote outside the output view";
  return unclamped;
}

TEST(Conv2D, RandomShapesStridesPaddingAndSlices) {
  Random random(2024);
  int64_t outputs = 0;
  int64_t unclamped = 0;
  for (int n = 0; n < 300; ++n) {
    ConvCase c;
    c.kernel_h = random.Int(1, 7);
    c.kernel_w = random.Chance(0.7) ? c.kernel_h : random.Int(1, 7);
    c.stride_h = random.Int(1, 3);
    c.stride_w = random.Chance(0.7) ? c.stride_h : random.Int(1, 3);
    c.pad_top = random.Int(0, c.kernel_h - 1);
    c.pad_bottom = random.Int(0, c.kernel_h - 1);
    c.pad_left = random.Int(0, c.kernel_w - 1);
    c.pad_right = random.Int(0, c.kernel_w - 1);
    c.in_h = random.Int(std::max(1, c.kernel_h - c.pad_top - c.pad_bottom), 15);
    c.in_w = random.Int(std::max(1, c.kernel_w - c.pad_left - c.pad_right), 15);
    c.in_c = random.Int(1, 19);
    c.out_c = random.Int(1, 13);
    const int64_t result = CheckConv(c, random, random.Chance(0.7), random.Chance(0.5));
    ASSERT_GE(result, 0) << "case " << n << ": " << c.in_h << "x" << c.in_w << "x" << c.in_c << " -> " << c.out_c
                         << " kernel " << c.kernel_h << "x" << c.kernel_w << " stride " << c.stride_h << "x"
                         << c.stride_w << " pads " << c.pad_top << "," << c.pad_bottom << "," << c.pad_left << ","
                         << c.pad_right;
    unclamped += result;
    outputs += ConvOutputSize(c.in_h, c.kernel_h, c.stride_h, c.pad_top, c.pad_bottom) *
               ConvOutputSize(c.in_w, c.kernel_w, c.stride_w, c.pad_left, c.pad_right) * c.out_c;
  }
  // The multipliers are chosen so most outputs land inside the int8 range.
  EXPECT_GT(unclamped, outputs / 2) << unclamped << " of " << outputs << " outputs were not clamped";
}

TEST(Conv2D, GoogLeNetLikeLayers) {
  Random random(5);
  // 7x7 stride 2 pad 3 stem on an odd input, 1x1 projections, 3x3 and 5x5 same-padding.
  const ConvCase cases[] = {
      {23, 19, 3, 8, 7, 7, 2, 2, 3, 3, 3, 3},
      {9, 9, 32, 16, 1, 1, 1, 1, 0, 0, 0, 0},
      {7, 8, 12, 10, 3, 3, 1, 1, 1, 1, 1, 1},
      {7, 7, 6, 5, 5, 5, 1, 1, 2, 2, 2, 2},
  };
  for (const ConvCase& c : cases) EXPECT_GT(CheckConv(c, random, true, true), 0);
}

// The largest accumulators the verifier lets through (K * 255 * 128 + |bias| < 2^31), in both
// signs: no int32 overflow (UBSan checks that) and the saturating end of the requantization.
TEST(Conv2D, AccumulatorAtTheVerifierBound) {
  const int32_t in_c = 65000;  // 65000 * 255 * 128 = 2121600000
  const int32_t bias_limit = INT32_MAX - in_c * 255 * 128;
  for (const int sign : {1, -1}) {
    // (in - zp) * w = (-128 - 127) * -128 or (127 + 128) * -128 = +-32640 on every tap.
    const std::vector<int8_t> input(size_t(in_c), static_cast<int8_t>(sign > 0 ? -128 : 127));
    const std::vector<int8_t> filter(size_t(in_c), -128);
    const std::vector<int32_t> bias = {sign * bias_limit};
    RequantData requant;
    requant.multiplier = {int32_t{1} << 30};
    requant.shift = {-24};
    Conv2DParams params;
    params.input_zero_point = sign > 0 ? 127 : -128;
    params.requant = requant.View();
    int8_t out = 0;
    ReferenceKernels().conv2d(params, ConstInt8View{input.data(), 1, 1, in_c, in_c},
                              ConvFilter{filter.data(), bias.data(), 1, 1, 1, in_c}, Int8View{&out, 1, 1, 1, 1});
    const int64_t acc = int64_t{bias[0]} + int64_t{sign} * in_c * 32640;
    EXPECT_EQ(acc, sign * int64_t{INT32_MAX});
    EXPECT_EQ(out, requant.Apply(acc, 0));
    EXPECT_EQ(out, sign * 64);  // (2^31 - 1) / 2^25 rounded
  }
}

}  // namespace
}  // namespace kestrel::kernels
