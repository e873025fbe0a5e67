// Pose output: the position requantized to Q15.16, the quaternion normalised to Q1.30 by the
// integer algorithm of docs/integer-arithmetic.md ("Pose output"). The algorithm's steps are
// recomputed here in long double (exact at every step where it matters, see the comments), and
// the result is measured against the ideal q / |q|.
#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <random>

#include "kernel_test_support.h"
#include "kestrel/kernels/reference.h"

namespace kestrel::kernels {
namespace {

using Quaternion = std::array<int32_t, 4>;

Quaternion Normalise(const Quaternion& q) {
  int32_t pose[kPoseOutputSize] = {};
  const int32_t position[3] = {0, 0, 0};
  PoseOutputParams params;
  params.position_multiplier = int32_t{1} << 30;
  ReferenceKernels().pose_output(params, position, q.data(), pose);
  return Quaternion{pose[3], pose[4], pose[5], pose[6]};
}

// The documented steps. long double (64-bit significand) holds every b_i (<= 2^30), b_i^2 and
// their sum (< 2^63) exactly, and the rounded divisions are decided correctly (the quotient's
// rounding error is below 2^-33, a non-tie is at least 2^-32 from a half).
Quaternion DocumentedAlgorithm(const Quaternion& q) {
  long double largest = 0;
  for (const int32_t v : q) largest = std::fmax(largest, std::fabs(static_cast<long double>(v)));
  if (largest == 0) return Quaternion{int32_t{1} << 30, 0, 0, 0};
  const int bit_length = std::ilogb(largest) + 1;
  std::array<long double, 4> b;
  for (int i = 0; i < 4; ++i) {
    const long double scaled = std::ldexp(static_cast<long double>(q[size_t(i)]), 30 - bit_length);
    b[size_t(i)] = bit_length <= 30 ? scaled : std::round(scaled);  // round: ties away from zero
  }
  int first = 0;
  while (b[size_t(first)] == 0) ++first;
  if (b[size_t(first)] < 0) {
    for (long double& v : b) v = -v;
  }
  long double sum = 0;
  for (const long double v : b) sum += v * v;
  // The nearest integer to sqrt(sum), fixed up by its definition (2n - 1)^2 < 4 sum < (2n + 1)^2.
  const unsigned __int128 four_sum = static_cast<unsigned __int128>(static_cast<uint64_t>(sum)) * 4;
  uint64_t n = static_cast<uint64_t>(std::llround(std::sqrt(sum)));
  while (static_cast<unsigned __int128>(2 * n + 1) * (2 * n + 1) < four_sum) ++n;
  while (static_cast<unsigned __int128>(2 * n - 1) * (2 * n - 1) > four_sum) --n;
  Quaternion out;
  for (int i = 0; i < 4; ++i) {
    out[size_t(i)] = static_cast<int32_t>(std::round(std::ldexp(b[size_t(i)], 30) / static_cast<long double>(n)));
  }
  return out;
}

struct Accuracy {
  double max_component_error_lsb = 0;  // |out - 2^30 q / |q|| with q's sign made canonical
  double max_length_error = 0;         // ||out| / 2^30 - 1|
};

void Measure(const Quaternion& q, const Quaternion& out, Accuracy* accuracy) {
  long double norm = 0;
  for (const int32_t v : q) norm += static_cast<long double>(v) * v;
  norm = std::sqrt(norm);
  // q and -q are one rotation: compare with the one the output chose.
  long double dot = 0;
  for (int i = 0; i < 4; ++i) dot += static_cast<long double>(q[size_t(i)]) * out[size_t(i)];
  const int sign = dot < 0 ? -1 : 1;
  long double length = 0;
  for (int i = 0; i < 4; ++i) {
    const long double ideal = sign * std::ldexp(q[size_t(i)] / norm, 30);
    accuracy->max_component_error_lsb =
        std::fmax(accuracy->max_component_error_lsb, double(std::fabs(out[size_t(i)] - ideal)));
    length += std::ldexp(static_cast<long double>(out[size_t(i)]), -30) *
              std::ldexp(static_cast<long double>(out[size_t(i)]), -30);
  }
  accuracy->max_length_error = std::fmax(accuracy->max_length_error, double(std::fabs(std::sqrt(length) - 1)));
}

TEST(PoseOutput, QuaternionFollowsTheDocumentedAlgorithmAtEveryMagnitude) {
  testing::Random random(23);
  std::mt19937 engine(29);
  std::normal_distribution<double> normal;
  Accuracy accuracy;
  for (int n = 0; n < 300000; ++n) {
    // A random direction scaled to a random magnitude between 1 and 2^31.
    const double magnitude = std::ldexp(1.0, random.Int(0, 31)) * random.Real(0.5, 1.0);
    double v[4];
    double largest = 0;
    for (double& x : v) {
      x = normal(engine);
      largest = std::fmax(largest, std::fabs(x));
    }
    Quaternion q;
    for (int i = 0; i < 4; ++i) {
      q[size_t(i)] = static_cast<int32_t>(
          std::fmax(-2147483648.0, std::fmin(2147483647.0, std::round(v[i] / largest * magnitude))));
    }
    if (q == Quaternion{0, 0, 0, 0}) continue;
    const Quaternion out = Normalise(q);
    ASSERT_EQ(out, DocumentedAlgorithm(q)) << q[0] << " " << q[1] << " " << q[2] << " " << q[3];
    ASSERT_GE(out[0], 0);
    Measure(q, out, &accuracy);
  }
  std::printf("pose output: max component error %.3f LSB of 2^-30, max unit-length error %.3g\n",
              accuracy.max_component_error_lsb, accuracy.max_length_error);
  RecordProperty("max_component_error_lsb", std::to_string(accuracy.max_component_error_lsb));
  RecordProperty("max_length_error", std::to_string(accuracy.max_length_error));
  EXPECT_LE(accuracy.max_component_error_lsb, 2.5);
  EXPECT_LE(accuracy.max_length_error, 3e-9);
}

TEST(PoseOutput, ExactCases) {
  const int32_t half = int32_t{1} << 29;
  EXPECT_EQ(Normalise({0, 0, 0, 0}), (Quaternion{int32_t{1} << 30, 0, 0, 0}));  // identity
  EXPECT_EQ(Normalise({1, 0, 0, 0}), (Quaternion{int32_t{1} << 30, 0, 0, 0}));
  EXPECT_EQ(Normalise({1, 1, 1, 1}), (Quaternion{half, half, half, half}));
  EXPECT_EQ(Normalise({INT32_MIN, 0, 0, 0}), (Quaternion{int32_t{1} << 30, 0, 0, 0}));
  EXPECT_EQ(Normalise({INT32_MIN, INT32_MIN, INT32_MIN, INT32_MIN}), (Quaternion{half, half, half, half}));
  EXPECT_EQ(Normalise({INT32_MAX, INT32_MAX, INT32_MAX, INT32_MAX}), (Quaternion{half, half, half, half}));
  EXPECT_EQ(Normalise({0, 3, -4, 0}), (Quaternion{0, 644245094, -858993459, 0}));  // 0.6, -0.8
  EXPECT_EQ(Normalise({INT32_MIN, INT32_MAX, 0, 0}), DocumentedAlgorithm({INT32_MIN, INT32_MAX, 0, 0}));
  EXPECT_EQ(Normalise({0, 0, INT32_MIN, 1}), DocumentedAlgorithm({0, 0, INT32_MIN, 1}));
}

TEST(PoseOutput, HemisphereIsCanonical) {
  const int32_t one = int32_t{1} << 30;
  EXPECT_EQ(Normalise({-5, 0, 0, 0}), (Quaternion{one, 0, 0, 0}));
  EXPECT_EQ(Normalise({-3, 4, 0, 0}), (Quaternion{644245094, -858993459, 0, 0}));
  // w == 0: q and -q both have w >= 0; the first nonzero component is made positive.
  EXPECT_EQ(Normalise({0, -3, 4, 0}), (Quaternion{0, 644245094, -858993459, 0}));
  EXPECT_EQ(Normalise({0, 0, 0, -7}), (Quaternion{0, 0, 0, one}));
  EXPECT_EQ(Normalise({0, 0, -1, 1}), Normalise({0, 0, 1, -1}));
}

TEST(PoseOutput, PositionIsRequantizedToQ16) {
  testing::Random random(47);
  for (int n = 0; n < 100000; ++n) {
    // A regressor scale s: metres = s * q, and Q15.16 wants s * 2^16.
    const testing::QuantizedMultiplier m =
        testing::QuantizeMultiplier(std::ldexp(random.Real(0.5, 1.0), random.Int(-30, 20)));
    PoseOutputParams params{m.multiplier, m.shift};
    const int32_t position[3] = {random.Int(INT32_MIN, INT32_MAX), random.Int(-100000, 100000), random.Int(-3, 3)};
    const int32_t orientation[4] = {1, 0, 0, 0};
    int32_t pose[kPoseOutputSize] = {};
    ReferenceKernels().pose_output(params, position, orientation, pose);
    for (int i = 0; i < 3; ++i) {
      ASSERT_EQ(pose[i], testing::DefinedMultiplyByQuantizedMultiplier(position[i], m.multiplier, m.shift));
    }
  }
}

}  // namespace
}  // namespace kestrel::kernels
