// Requantization of int32 accumulators (docs/integer-arithmetic.md, "Requantization"): the
// TFLite/TFLM default "double rounding" scheme, built on gemmlowp's fixed-point primitives.
//
// A real multiplier m > 0 is stored as (multiplier, shift) with
//   m = multiplier * 2^(shift - 31),   multiplier in [2^30, 2^31)   (frexp of m)
// and applied to an accumulator in two rounding steps:
//   x = saturate_int32(acc * 2^max(shift, 0))                      exact or saturated
//   y = SaturatingRoundingDoublingHighMul(x, multiplier)            round(x * multiplier / 2^31), ties up
//   r = RoundingDivideByPOT(y, max(-shift, 0))                      round(y / 2^right), ties away from 0
#ifndef KESTREL_KERNELS_REQUANTIZE_H_
#define KESTREL_KERNELS_REQUANTIZE_H_

#include <cstdint>

#include "gemmlowp/fixedpoint/fixedpoint.h"
#include "kestrel/kernels/kernel_types.h"

namespace kestrel::kernels {

// The shifts a (multiplier, shift) pair may use. Left: |acc| * 2^31 <= 2^62 still fits int64
// before the clamp. Right: RoundingDivideByPOT is defined for exponents 0..31. The verifier
// rejects every other shift.
constexpr int32_t kMinRequantShift = -31;
constexpr int32_t kMaxRequantShift = 31;

inline int32_t SaturateToInt32(int64_t x) {
  return x < INT32_MIN ? INT32_MIN : (x > INT32_MAX ? INT32_MAX : static_cast<int32_t>(x));
}

// x * 2^exponent saturated to int32, exponent in [0, 31]. The product is formed in int64,
// where it cannot overflow, so every x is defined (gemmlowp's ShiftLeft does the same for
// compile-time exponents only).
inline int32_t SaturatingShiftLeft(int32_t x, int exponent) {
  return SaturateToInt32(int64_t{x} * (int64_t{1} << exponent));
}

// acc * multiplier * 2^(shift - 31) with the two roundings above. Defined for every acc and
// multiplier; shift must lie in [kMinRequantShift, kMaxRequantShift].
//   SaturatingRoundingDoublingHighMul(x, M) = floor((x * M + 2^30) / 2^31), except that
//     x = M = INT32_MIN (not a valid multiplier) saturates to INT32_MAX.
//   RoundingDivideByPOT(y, e) = floor(y / 2^e + 1/2) for y >= 0, ceil(y / 2^e - 1/2) for y < 0.
inline int32_t MultiplyByQuantizedMultiplier(int32_t acc, int32_t multiplier, int32_t shift) {
  const int left = shift > 0 ? shift : 0;
  const int right = shift > 0 ? 0 : -shift;
  const int32_t high = gemmlowp::SaturatingRoundingDoublingHighMul(SaturatingShiftLeft(acc, left), multiplier);
  return gemmlowp::RoundingDivideByPOT(high, right);
}

// clamp(value + zero_point, min, max); the sum is formed in int64 so no zero point overflows it.
inline int32_t AddZeroPointAndClamp(int32_t value, int32_t zero_point, int32_t min, int32_t max) {
  const int64_t shifted = int64_t{value} + zero_point;
  return static_cast<int32_t>(shifted < min ? min : (shifted > max ? max : shifted));
}

// The output value of channel `channel` (kernel_types.h, Requantization): one (multiplier,
// shift) pair for every channel when requant.count == 1, else pair `channel`.
inline int32_t Requantize(int32_t acc, const Requantization& requant, int32_t channel) {
  const int32_t i = requant.count == 1 ? 0 : channel;
  return AddZeroPointAndClamp(MultiplyByQuantizedMultiplier(acc, requant.multiplier[i], requant.shift[i]),
                              requant.output_zero_point, requant.output_min, requant.output_max);
}

}  // namespace kestrel::kernels

#endif  // KESTREL_KERNELS_REQUANTIZE_H_
