// Fully connected (int8 and int32 outputs) against int64 dot products and the requantization's
// definition (kernel_test_support.h).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <vector>

#include "kernel_test_support.h"
#include "kestrel/kernels/reference.h"

namespace kestrel::kernels {
namespace {

using testing::Random;
using testing::RequantData;

struct FcCase {
  int32_t input_size;
  int32_t output_size;
  std::vector<int8_t> input;
  std::vector<int8_t> weights;
  std::vector<int32_t> bias;
  int32_t input_zero_point;
  RequantData requant;

  FullyConnectedParams Params() const {
    FullyConnectedParams p;
    p.input_size = input_size;
    p.output_size = output_size;
    p.input_zero_point = input_zero_point;
    p.requant = requant.View();
    return p;
  }
  int64_t Accumulator(int32_t o) const {
    int64_t acc = bias[size_t(o)];
    for (int32_t k = 0; k < input_size; ++k) {
      acc += (int64_t{input[size_t(k)]} - input_zero_point) * weights[size_t(o) * size_t(input_size) + size_t(k)];
    }
    return acc;
  }
};

FcCase RandomCase(Random& random, bool int32_output) {
  FcCase c;
  c.input_size = random.Int(1, 700);
  c.output_size = random.Int(1, 40);
  c.input = random.Int8s(size_t(c.input_size));
  c.weights = random.Int8s(size_t(c.input_size) * size_t(c.output_size), -127, 127);
  c.input_zero_point = random.Int(-128, 127);
  const double acc_std = std::sqrt(double(c.input_size)) * 74.0 * 73.0;
  c.bias = random.Int32s(size_t(c.output_size), -int32_t(acc_std), int32_t(acc_std));
  const bool per_channel = random.Chance(0.7);
  for (int32_t o = 0; o < (per_channel ? c.output_size : 1); ++o) {
    // int32 outputs (a regressor) keep more than int8's range; some shift left.
    const double real =
        int32_output ? std::ldexp(random.Real(0.5, 1.0), random.Int(-20, 20)) : random.Real(20.0, 60.0) / acc_std;
    const testing::QuantizedMultiplier q = testing::QuantizeMultiplier(real);
    c.requant.multiplier.push_back(q.multiplier);
    c.requant.shift.push_back(q.shift);
  }
  if (int32_output) {
    c.requant.output_min = INT32_MIN;
    c.requant.output_max = INT32_MAX;
  } else {
    c.requant.output_zero_point = random.Int(-30, 30);
    c.requant.output_min = random.Chance(0.5) ? c.requant.output_zero_point : -128;
  }
  return c;
}

TEST(FullyConnected, Int8OutputOnRandomSizes) {
  Random random(17);
  int64_t outputs = 0;
  int64_t unclamped = 0;
  for (int n = 0; n < 300; ++n) {
    const FcCase c = RandomCase(random, false);
    std::vector<int8_t> out(size_t(c.output_size) + 8, 55);
    ReferenceKernels().fully_connected_int8(c.Params(), c.input.data(), c.weights.data(), c.bias.data(), out.data());
    for (int32_t o = 0; o < c.output_size; ++o) {
      const int32_t expected = c.requant.Apply(c.Accumulator(o), size_t(o));
      ASSERT_EQ(out[size_t(o)], expected) << "case " << n << " output " << o;
      if (expected != c.requant.output_min && expected != 127) ++unclamped;
    }
    for (size_t i = size_t(c.output_size); i < out.size(); ++i) ASSERT_EQ(out[i], 55) << "wrote past the output";
    outputs += c.output_size;
  }
  EXPECT_GT(unclamped, outputs / 2);
}

TEST(FullyConnected, Int32OutputOnRandomSizes) {
  Random random(19);
  int saturated = 0;
  for (int n = 0; n < 300; ++n) {
    const FcCase c = RandomCase(random, true);
    std::vector<int32_t> out(size_t(c.output_size) + 4, 55);
    ReferenceKernels().fully_connected_int32(c.Params(), c.input.data(), c.weights.data(), c.bias.data(), out.data());
    for (int32_t o = 0; o < c.output_size; ++o) {
      const int32_t expected = c.requant.Apply(c.Accumulator(o), size_t(o));
      ASSERT_EQ(out[size_t(o)], expected) << "case " << n << " output " << o;
      const int32_t shift = c.requant.shift[c.requant.shift.size() == 1 ? 0 : size_t(o)];
      if (shift > 0 && std::ldexp(std::fabs(double(c.Accumulator(o))), shift) > INT32_MAX) ++saturated;
    }
    for (size_t i = size_t(c.output_size); i < out.size(); ++i) ASSERT_EQ(out[i], 55) << "wrote past the output";
  }
  EXPECT_GT(saturated, 100);  // the saturating left shift is exercised too
}

// The verifier's bound K * 255 * 128 + |bias| < 2^31 reached in both signs.
TEST(FullyConnected, AccumulatorAtTheVerifierBound) {
  FcCase c;
  c.input_size = 65000;
  c.output_size = 2;
  c.input_zero_point = 127;
  c.input.assign(size_t(c.input_size), -128);  // in - zp = -255
  c.weights.assign(size_t(c.input_size) * 2, -128);
  for (size_t k = size_t(c.input_size); k < c.weights.size(); ++k) c.weights[k] = 127;
  const int32_t bias_limit = INT32_MAX - c.input_size * 255 * 128;
  c.bias = {bias_limit, -bias_limit};
  c.requant.multiplier = {int32_t{1} << 30};
  c.requant.shift = {-3};
  c.requant.output_min = INT32_MIN;
  c.requant.output_max = INT32_MAX;
  std::vector<int32_t> out(2);
  ReferenceKernels().fully_connected_int32(c.Params(), c.input.data(), c.weights.data(), c.bias.data(), out.data());
  EXPECT_EQ(c.Accumulator(0), INT32_MAX);
  for (int32_t o = 0; o < 2; ++o) EXPECT_EQ(out[size_t(o)], c.requant.Apply(c.Accumulator(o), size_t(o)));
  EXPECT_EQ(out[0], int32_t{1} << 27);  // (2^31 - 1) / 2^4 rounded
}

}  // namespace
}  // namespace kestrel::kernels
