// The requantization lanes of the optimised kernels (docs/integer-arithmetic.md,
// "Requantization"), written once over each ISA's primitives (gemmlowp's fixedpoint.h pattern):
//   clamp(RDBPOT(SRDHM(saturate(x * 2^left), multiplier), right), low, high) + zero_point
// per int32 lane, bit for bit MultiplyByQuantizedMultiplier (kestrel/kernels/requantize.h) and
// then the clamp. The bounds are relative to the zero point (ConvProblem::clamp_low), so the
// clamp and the sum stay exact in int32.
//
// An ISA supplies Int32Vec, Load, Dup, Add, Min and Max (VectorLaneOps writes them and the other
// operations that are one instruction of the same meaning on every ISA once), and the three
// steps, each with an operand prepared once per block of lanes from the multipliers or shifts:
//   LeftShift PrepareLeftShift(shift)     SaturatingShiftLeft(x, LeftShift)   by max(shift, 0)
//   Multiplier PrepareMultiplier(m)       SaturatingRoundingDoublingHighMul(x, Multiplier)
//   RightShift PrepareRightShift(shift)   RoundingDivideByPOT(x, RightShift)  by max(-shift, 0)
// NEON has instructions for the steps (isa_neon_lanes.h); x86 has none, and its two ISAs compose
// them of lane operations in one way (ComposedRequantSteps). An ISA may also supply a shorter
// exact form for the cases it covers (OneRounding, see WithRequantization).
//
// Internal linkage, for the reason conv_driver.h gives.
#ifndef KESTREL_KERNELS_OPTIMIZED_REQUANT_LANES_H_
#define KESTREL_KERNELS_OPTIMIZED_REQUANT_LANES_H_

#include <cstdint>
#include <cstring>
#include <type_traits>

namespace kestrel::kernels::optimized {
namespace {  // internal linkage: every ISA translation unit keeps its own copy (see conv_driver.h)

// The lane operations that are the same instruction on every ISA, in GCC's vector types (as
// pool_driver.h), over L::Int32Vec, the ISA's int32 vector. The int32 sums and left shifts
// wrap, as the instructions do.
template <class L>
struct VectorLaneOps : L {
  using Vec = typename L::Int32Vec;
  typedef int32_t I32 __attribute__((vector_size(sizeof(Vec))));
  typedef uint32_t U32 __attribute__((vector_size(sizeof(Vec))));
  typedef int64_t I64 __attribute__((vector_size(sizeof(Vec))));
  typedef uint64_t U64 __attribute__((vector_size(sizeof(Vec))));
  static constexpr int32_t kLanes = sizeof(Vec) / sizeof(int32_t);

  static Vec Load(const int32_t* p) {
    Vec v;
    std::memcpy(&v, p, sizeof(v));
    return v;
  }
  static Vec Dup(int32_t x) { return (Vec)(I32{} + x); }
  static Vec Add(Vec a, Vec b) { return (Vec)((U32)a + (U32)b); }
  static Vec Sub(Vec a, Vec b) { return (Vec)((U32)a - (U32)b); }
  static Vec Min(Vec a, Vec b) { return (Vec)((I32)a < (I32)b ? (I32)a : (I32)b); }
  static Vec Max(Vec a, Vec b) { return (Vec)((I32)a > (I32)b ? (I32)a : (I32)b); }
  static Vec And(Vec a, Vec b) { return (Vec)((U32)a & (U32)b); }
  static Vec Xor(Vec a, Vec b) { return (Vec)((U32)a ^ (U32)b); }
  // By per-lane amounts, each in [0, 31].
  static Vec ShiftLeft(Vec x, Vec amounts) { return (Vec)((U32)x << (U32)amounts); }
  static Vec ShiftRight(Vec x, Vec amounts) { return (Vec)((I32)x >> (I32)amounts); }
  static Vec ShiftRightArithmetic(Vec x, int bits) { return (Vec)((I32)x >> bits); }
  static Vec ShiftRightLogical(Vec x, int bits) { return (Vec)((U32)x >> bits); }
  // On 64-bit lanes.
  static Vec Dup64(int64_t x) { return (Vec)(I64{} + x); }
  static Vec Add64(Vec a, Vec b) { return (Vec)((U64)a + (U64)b); }
  static Vec OddLanesToEven(Vec x) { return (Vec)((U64)x >> 32); }
};

// The three steps of lane operations, for x86. L supplies VectorLaneOps and: Mask (a vector of
// all-ones lanes, or a mask register) with MaskIfEqual, MaskIfGreaterThan, & and Any;
// Select(mask, a, b) (a where set); IncrementWhere(mask, x); MulEvenLanes (the 64-bit products
// of the even int32 lanes) and Bits31To62 (bits 31..62 of one vector's 64-bit lanes into the even
// int32 lanes, of the other's into the odd ones).
template <class L>
struct ComposedRequantSteps : L {
  using Vec = typename L::Int32Vec;

  struct LeftShift {
    Vec amount;
    bool any;  // some lane shifts (else the step is skipped)
  };
  static LeftShift PrepareLeftShift(Vec shift) {
    const Vec zero = L::Dup(0);
    const Vec left = L::Max(shift, zero);
    return {left, L::Any(L::MaskIfGreaterThan(left, zero))};
  }
  // x * 2^left overflows exactly when shifting back does not restore x; it then saturates
  // towards x's sign: (x >> 31) ^ INT32_MAX is INT32_MAX for x >= 0 and INT32_MIN below.
  static Vec SaturatingShiftLeft(Vec x, const LeftShift& left) {
    if (!left.any) return x;
    const Vec shifted = L::ShiftLeft(x, left.amount);
    const Vec saturated = L::Xor(L::ShiftRightArithmetic(x, 31), L::Dup(INT32_MAX));
    return L::Select(L::MaskIfEqual(L::ShiftRight(shifted, left.amount), x), shifted, saturated);
  }

  struct Multiplier {
    Vec value, odd;  // odd: the odd lanes' multipliers in the even lanes, for MulEvenLanes
    bool any_min;    // some multiplier is INT32_MIN (the one SRDHM overflow)
  };
  static Multiplier PrepareMultiplier(Vec multiplier) {
    return {multiplier, L::OddLanesToEven(multiplier), L::Any(L::MaskIfEqual(multiplier, L::Dup(INT32_MIN)))};
  }
  // floor((x * M + 2^30) / 2^31): bits 31..62 of the 64-bit sums of the even and the odd lanes;
  // x = M = INT32_MIN saturates to INT32_MAX.
  static Vec SaturatingRoundingDoublingHighMul(Vec x, const Multiplier& m) {
    const Vec nudge = L::Dup64(int64_t{1} << 30);
    const Vec even = L::Add64(L::MulEvenLanes(x, m.value), nudge);
    const Vec odd = L::Add64(L::MulEvenLanes(L::OddLanesToEven(x), m.odd), nudge);
    const Vec high = L::Bits31To62(even, odd);
    if (!m.any_min) return high;
    const Vec min = L::Dup(INT32_MIN);
    return L::Select(L::MaskIfEqual(x, min) & L::MaskIfEqual(m.value, min), L::Dup(INT32_MAX), high);
  }

  struct RightShift {
    Vec amount, remainder_mask, remainder_half;  // e, 2^e - 1, (2^e - 1) / 2
  };
  static RightShift PrepareRightShift(Vec shift) {
    const Vec zero = L::Dup(0);
    const Vec one = L::Dup(1);
    const Vec right = L::Max(L::Sub(zero, shift), zero);
    const Vec mask = L::Sub(L::ShiftLeft(one, right), one);
    return {right, mask, L::ShiftRightLogical(mask, 1)};
  }
  // gemmlowp's formulation: (x >> e) + (remainder > (2^e - 1) / 2 + (x < 0)), with
  // remainder = x & (2^e - 1): ties round up for x >= 0 and down below, i.e. away from zero.
  static Vec RoundingDivideByPOT(Vec x, const RightShift& right) {
    const Vec remainder = L::And(x, right.remainder_mask);
    const Vec threshold = L::Add(right.remainder_half, L::ShiftRightLogical(x, 31));
    return L::IncrementWhere(L::MaskIfGreaterThan(remainder, threshold), L::ShiftRight(x, right.amount));
  }
};

// The prepared constants of Isa::kLanes lanes.
template <class Isa>
struct RequantLanes {
  typename Isa::LeftShift left;
  typename Isa::Multiplier multiplier;
  typename Isa::RightShift right;
  typename Isa::Int32Vec zero_point, low, high;
};

template <class Isa>
inline RequantLanes<Isa> PrepareRequant(const int32_t* multiplier, const int32_t* shift, int32_t zero_point,
                                        int32_t low, int32_t high) {
  const typename Isa::Int32Vec s = Isa::Load(shift);
  RequantLanes<Isa> q;
  q.left = Isa::PrepareLeftShift(s);
  q.multiplier = Isa::PrepareMultiplier(Isa::Load(multiplier));
  q.right = Isa::PrepareRightShift(s);
  q.zero_point = Isa::Dup(zero_point);
  q.low = Isa::Dup(low);
  q.high = Isa::Dup(high);
  return q;
}

template <class Isa>
inline typename Isa::Int32Vec Requantize(typename Isa::Int32Vec x, const RequantLanes<Isa>& q) {
  const typename Isa::Int32Vec high =
      Isa::SaturatingRoundingDoublingHighMul(Isa::SaturatingShiftLeft(x, q.left), q.multiplier);
  const typename Isa::Int32Vec rounded = Isa::RoundingDivideByPOT(high, q.right);
  return Isa::Add(Isa::Min(Isa::Max(rounded, q.low), q.high), q.zero_point);
}

// Whether Isa has a shorter exact form for int8 outputs: OneRounding, prepared by
// `bool PrepareOneRounding(multiplier, shift, zero_point, low, high, OneRounding*)` (false where
// it does not apply) and applied by RequantizeOnce(x, OneRounding), which may leave the clamp to
// the int8 store's saturation.
template <class Isa, class = void>
struct HasOneRounding : std::false_type {};
template <class Isa>
struct HasOneRounding<Isa, std::void_t<typename Isa::OneRounding>> : std::true_type {};

// Calls body(requantize), where requantize(x) is the requantization of lanes x with these
// multipliers and shifts: the one-rounding form where the ISA has one and it applies, else the
// general form. body runs the per-pixel loop, so each form gets its own loop.
template <class Isa, bool kInt8Store, typename Body>
inline void WithRequantization(const int32_t* multiplier, const int32_t* shift, int32_t zero_point, int32_t low,
                               int32_t high, Body&& body) {
  using Vec = typename Isa::Int32Vec;
  if constexpr (kInt8Store && HasOneRounding<Isa>::value) {
    typename Isa::OneRounding once;
    if (Isa::PrepareOneRounding(multiplier, shift, zero_point, low, high, &once)) {
      body([&once](Vec x) { return Isa::RequantizeOnce(x, once); });
      return;
    }
  }
  const RequantLanes<Isa> q = PrepareRequant<Isa>(multiplier, shift, zero_point, low, high);
  body([&q](Vec x) { return Requantize<Isa>(x, q); });
}

}  // namespace
}  // namespace kestrel::kernels::optimized

#endif  // KESTREL_KERNELS_OPTIMIZED_REQUANT_LANES_H_
