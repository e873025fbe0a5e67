// MultiplyByQuantizedMultiplier and Requantize against the definition of the requantization
// (docs/integer-arithmetic.md), on corner cases and at random.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <vector>

#include "kernel_test_support.h"
#include "kestrel/kernels/requantize.h"

namespace kestrel::kernels {
namespace {

using testing::DefinedMultiplyByQuantizedMultiplier;

constexpr int32_t kTwo30 = int32_t{1} << 30;

TEST(Requantize, CornerCasesMatchTheDefinition) {
  const std::vector<int32_t> accumulators = {
      INT32_MIN, INT32_MIN + 1, -kTwo30 - 1, -kTwo30,       -65537,   -3, -2, -1, 0, 1, 2,
      3,         65537,         kTwo30,      INT32_MAX - 1, INT32_MAX};
  const std::vector<int32_t> multipliers = {kTwo30, kTwo30 + 1, 1518500250, INT32_MAX - 1, INT32_MAX};
  int checked = 0;
  for (int32_t shift = kMinRequantShift; shift <= kMaxRequantShift; ++shift) {
    for (const int32_t m : multipliers) {
      for (const int32_t acc : accumulators) {
        ASSERT_EQ(MultiplyByQuantizedMultiplier(acc, m, shift), DefinedMultiplyByQuantizedMultiplier(acc, m, shift))
            << "acc " << acc << " multiplier " << m << " shift " << shift;
        ++checked;
      }
    }
  }
  EXPECT_EQ(checked, 63 * 5 * 16);
}

TEST(Requantize, KnownValuesAtTheEnds) {
  // 2^30 / 2^31 = 1/2: the high multiply halves, ties go up (toward +infinity).
  EXPECT_EQ(MultiplyByQuantizedMultiplier(3, kTwo30, 0), 2);    // 1.5 -> 2
  EXPECT_EQ(MultiplyByQuantizedMultiplier(-3, kTwo30, 0), -1);  // -1.5 -> -1
  EXPECT_EQ(MultiplyByQuantizedMultiplier(5, kTwo30, 0), 3);    // 2.5 -> 3
  EXPECT_EQ(MultiplyByQuantizedMultiplier(-5, kTwo30, 0), -2);  // -2.5 -> -2
  // The right shift rounds ties away from zero: 2 * 1/2 = 1, then 1 / 2 = 0.5 -> 1; -0.5 -> -1.
  EXPECT_EQ(MultiplyByQuantizedMultiplier(2, kTwo30, -1), 1);
  EXPECT_EQ(MultiplyByQuantizedMultiplier(-2, kTwo30, -1), -1);
  EXPECT_EQ(MultiplyByQuantizedMultiplier(6, kTwo30, -1), 2);    // 3 / 2 = 1.5 -> 2
  EXPECT_EQ(MultiplyByQuantizedMultiplier(-6, kTwo30, -1), -2);  // -1.5 -> -2
  // Double rounding: 1 * (2^31 - 1) / 2^31 rounds to 1 first, then 1 / 2 = 0.5 rounds to 1,
  // where one rounding of the exact 0.49999999977 would give 0.
  EXPECT_EQ(MultiplyByQuantizedMultiplier(1, INT32_MAX, -1), 1);
  EXPECT_EQ(MultiplyByQuantizedMultiplier(-1, INT32_MAX, -1), -1);
  // Shift 31 saturates every accumulator but 0 and -1 (-2^31 fits); m = 2^30 then halves it.
  EXPECT_EQ(MultiplyByQuantizedMultiplier(1, kTwo30, 31), kTwo30);
  EXPECT_EQ(MultiplyByQuantizedMultiplier(-1, kTwo30, 31), -kTwo30);
  EXPECT_EQ(MultiplyByQuantizedMultiplier(INT32_MAX, INT32_MAX, 31), INT32_MAX - 1);
  EXPECT_EQ(MultiplyByQuantizedMultiplier(INT32_MIN, INT32_MAX, 31), INT32_MIN + 1);
  EXPECT_EQ(MultiplyByQuantizedMultiplier(0, INT32_MAX, 31), 0);
  // Shift -31: (2^31 - 1)^2 / 2^62 is just below 1 and rounds to 1. INT32_MIN * 2^30 / 2^31 =
  // -2^30 exactly: shifted by 30 that is -1, by 31 it is -1/2, which rounds away from zero to -1.
  EXPECT_EQ(MultiplyByQuantizedMultiplier(INT32_MAX, INT32_MAX, -31), 1);
  EXPECT_EQ(MultiplyByQuantizedMultiplier(INT32_MIN, kTwo30, -30), -1);
  EXPECT_EQ(MultiplyByQuantizedMultiplier(INT32_MIN, kTwo30, -31), -1);
  EXPECT_EQ(MultiplyByQuantizedMultiplier(INT32_MIN, INT32_MAX, -31), -1);
  EXPECT_EQ(MultiplyByQuantizedMultiplier(kTwo30, kTwo30, -31), 0);  // 2^-2 -> 0
  // INT32_MIN times INT32_MIN is the one saturating high multiply (not a valid multiplier).
  EXPECT_EQ(MultiplyByQuantizedMultiplier(INT32_MIN, INT32_MIN, 0), INT32_MAX);
}

TEST(Requantize, RandomTriplesMatchTheDefinition) {
  testing::Random random(7);
  for (int n = 0; n < 2000000; ++n) {
    const int32_t acc = random.Chance(0.5) ? random.Int(INT32_MIN, INT32_MAX) : random.Int(-70000, 70000);
    const int32_t m = random.Chance(0.9) ? random.Int(kTwo30, INT32_MAX) : random.Int(INT32_MIN, INT32_MAX);
    const int32_t shift = random.Int(kMinRequantShift, kMaxRequantShift);
    ASSERT_EQ(MultiplyByQuantizedMultiplier(acc, m, shift), DefinedMultiplyByQuantizedMultiplier(acc, m, shift))
        << "acc " << acc << " multiplier " << m << " shift " << shift;
  }
}

// Outside saturation the double rounding stays within one unit of acc * m * 2^(shift - 31).
TEST(Requantize, WithinOneOfTheRealProduct) {
  testing::Random random(11);
  int checked = 0;
  for (int n = 0; n < 200000; ++n) {
    const int32_t shift = random.Int(-31, 8);
    const int32_t acc = random.Int(-(1 << 22), 1 << 22);
    const int32_t m = random.Int(kTwo30, INT32_MAX);
    const long double real = std::ldexp(static_cast<long double>(acc) * m, shift - 31);
    if (std::fabs(real) > 2.0e9L) continue;
    const long double error = MultiplyByQuantizedMultiplier(acc, m, shift) - real;
    ASSERT_LE(std::fabs(error), 1.0L) << "acc " << acc << " multiplier " << m << " shift " << shift;
    ++checked;
  }
  EXPECT_GT(checked, 100000);
}

TEST(Requantize, ZeroPointAndClampCannotOverflow) {
  EXPECT_EQ(AddZeroPointAndClamp(INT32_MAX, INT32_MAX, INT32_MIN, INT32_MAX), INT32_MAX);
  EXPECT_EQ(AddZeroPointAndClamp(INT32_MIN, INT32_MIN, INT32_MIN, INT32_MAX), INT32_MIN);
  EXPECT_EQ(AddZeroPointAndClamp(INT32_MAX, -128, -128, 127), 127);
  EXPECT_EQ(AddZeroPointAndClamp(-200, 100, -128, 127), -100);
  EXPECT_EQ(AddZeroPointAndClamp(-300, 100, -128, 127), -128);
  EXPECT_EQ(AddZeroPointAndClamp(-300, 100, 5, 127), 5);  // ReLU: the lower bound is the zero point
}

TEST(Requantize, PicksThePairOfTheChannel) {
  testing::RequantData data;
  data.multiplier = {kTwo30, 1518500250, INT32_MAX};
  data.shift = {-3, 0, 2};
  data.output_zero_point = -7;
  data.output_min = -100;
  data.output_max = 120;
  const Requantization per_channel = data.View();
  testing::RequantData single;
  single.multiplier = {1518500250};
  single.shift = {-1};
  single.output_zero_point = 3;
  const Requantization per_tensor = single.View();
  for (int32_t acc = -400; acc <= 400; acc += 7) {
    for (int32_t c = 0; c < 3; ++c) {
      ASSERT_EQ(Requantize(acc, per_channel, c), data.Apply(acc, c)) << "acc " << acc << " channel " << c;
      ASSERT_EQ(Requantize(acc, per_tensor, c), single.Apply(acc, c)) << "acc " << acc << " channel " << c;
    }
  }
}

TEST(Requantize, QuantizedMultiplierOfTheTestsIsInRange) {
  for (const double real : {1e-9, 0.0003, 0.25, 0.5, 0.9999999999, 1.0, 3.7, 1e6}) {
    const testing::QuantizedMultiplier q = testing::QuantizeMultiplier(real);
    EXPECT_GE(q.multiplier, kTwo30);
    EXPECT_LE(q.multiplier, INT32_MAX);
    EXPECT_NEAR(testing::RealMultiplier(q.multiplier, q.shift) / real, 1.0, 1e-9);
  }
}

}  // namespace
}  // namespace kestrel::kernels
