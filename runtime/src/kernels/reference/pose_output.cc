// Reference pose output stage (docs/integer-arithmetic.md, "Pose output").
#include <cstdint>

#include "kestrel/kernels/reference.h"
#include "kestrel/kernels/requantize.h"

namespace kestrel::kernels::reference {
namespace {

// The quaternion is scaled so its largest magnitude lies in [2^29, 2^30]: then the sum of the
// four squares is at most 4 * 2^60 = 2^62 (fits int64) and its square root is at least 2^29,
// so the square root's rounding costs at most 2^-30 relative.
constexpr int kScaledBits = 30;

int BitLength(uint64_t m) {
  int bits = 0;
  for (; m != 0; m >>= 1) ++bits;
  return bits;
}

// round(x / 2^exponent), ties away from zero, exponent >= 1, |x| <= 2^62.
int64_t RoundingShiftRight(int64_t x, int exponent) {
  const int64_t half = int64_t{1} << (exponent - 1);
  return x >= 0 ? (x + half) >> exponent : -((-x + half) >> exponent);
}

// floor(sqrt(s)), exact (bit by bit, two bits of s per result bit).
uint64_t FloorSqrt(uint64_t s) {
  uint64_t root = 0;
  uint64_t bit = uint64_t{1} << 62;
  while (bit > s) bit >>= 2;
  while (bit != 0) {
    if (s >= root + bit) {
      s -= root + bit;
      root = (root >> 1) + bit;
    } else {
      root >>= 1;
    }
    bit >>= 2;
  }
  return root;
}

// round(sqrt(s)): r = floor(sqrt(s)) goes up exactly when s > (r + 1/2)^2 = r^2 + r + 1/4,
// i.e. when s - r^2 > r (no integer s is a tie).
uint64_t RoundedSqrt(uint64_t s) {
  const uint64_t r = FloorSqrt(s);
  return s - r * r > r ? r + 1 : r;
}

// round(n / d), ties away from zero, d > 0: floor((2|n| + d) / 2d) with n's sign.
int64_t RoundedDivide(int64_t n, int64_t d) {
  const int64_t magnitude = (2 * (n < 0 ? -n : n) + d) / (2 * d);
  return n < 0 ? -magnitude : magnitude;
}

// q / |q| in Q1.30 with the first nonzero of (w, x, y, z) positive (so w >= 0):
//  1. m = max |q_i| (in int64: INT32_MIN has magnitude 2^31). m == 0 gives the identity.
//  2. b_i = q_i * 2^(30 - L) exactly when L = BitLength(m) <= 30, else
//     round(q_i / 2^(L - 30)) with ties away from zero; max |b_i| is in [2^29, 2^30].
//  3. If the first nonzero b_i is negative, every b_i is negated (q and -q are one rotation).
//  4. n = round(sqrt(sum b_i^2)), exact in integers; n >= max |b_i| >= 2^29.
//  5. out_i = round(b_i * 2^30 / n), ties away from zero; |out_i| <= 2^30.
void NormaliseQuaternion(const int32_t* q, int32_t* out) {
  int64_t b[4];
  uint64_t largest = 0;
  for (int i = 0; i < 4; ++i) {
    b[i] = q[i];
    const uint64_t magnitude = static_cast<uint64_t>(b[i] < 0 ? -b[i] : b[i]);
    if (magnitude > largest) largest = magnitude;
  }
  if (largest == 0) {
    out[0] = int32_t{1} << kQuaternionFractionBits;
    out[1] = out[2] = out[3] = 0;
    return;
  }
  const int length = BitLength(largest);
  for (int i = 0; i < 4; ++i) {
    b[i] = length <= kScaledBits ? b[i] * (int64_t{1} << (kScaledBits - length))
                                 : RoundingShiftRight(b[i], length - kScaledBits);
  }
  int first_nonzero = 0;
  while (b[first_nonzero] == 0) ++first_nonzero;  // some b_i is nonzero: max |b_i| >= 2^29
  if (b[first_nonzero] < 0) {
    for (int64_t& value : b) value = -value;
  }
  uint64_t sum_of_squares = 0;
  for (const int64_t value : b) sum_of_squares += static_cast<uint64_t>(value * value);
  const int64_t norm = static_cast<int64_t>(RoundedSqrt(sum_of_squares));
  for (int i = 0; i < 4; ++i) {
    out[i] = static_cast<int32_t>(RoundedDivide(b[i] * (int64_t{1} << kQuaternionFractionBits), norm));
  }
}

}  // namespace

void PoseOutput(const PoseOutputParams& params, const int32_t* position, const int32_t* orientation, int32_t* pose) {
  for (int i = 0; i < 3; ++i) {
    pose[i] = MultiplyByQuantizedMultiplier(position[i], params.position_multiplier, params.position_shift);
  }
  NormaliseQuaternion(orientation, pose + 3);
}

}  // namespace kestrel::kernels::reference
