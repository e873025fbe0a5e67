// What the two NEON kernel tables share (isa_neon.h, isa_neon_dot.h): the int8 panel (the input
// as it is: sdot and smull multiply signed bytes) and the primitives of the requantization lanes
// (requant_lanes.h), which NEON has as instructions: sqshl is the saturating left shift, sqrdmulh
// is exactly gemmlowp's SaturatingRoundingDoublingHighMul (ties up, INT32_MIN * INT32_MIN
// saturating), and RoundingDivideByPOT is gemmlowp's NEON formulation (fixedpoint_neon.h): a
// rounding shift right after subtracting 1 from negative values, which turns its ties-up into ties
// away from zero. gemmlowp's function negates the exponents in every call; here the negated
// exponents are the prepared operand, computed once per block of lanes.
#ifndef KESTREL_KERNELS_OPTIMIZED_ISA_NEON_LANES_H_
#define KESTREL_KERNELS_OPTIMIZED_ISA_NEON_LANES_H_

#include <arm_neon.h>

#include <cstdint>
#include <cstring>

#include "kernels/optimized/gemmlowp_local.h"
#include "kernels/optimized/panel_runs.h"
#include "kernels/optimized/requant_lanes.h"

namespace kestrel::kernels::optimized {
namespace {  // internal linkage: every ISA translation unit keeps its own copy (see conv_driver.h)

// The int32 vector that VectorLaneOps works on.
struct NeonInt32 {
  using Int32Vec = int32x4_t;
};

struct NeonLanes : VectorLaneOps<NeonInt32> {
  static constexpr int kVectorBytes = 16;  // register width, for the vectorised pools
  using PanelElement = int8_t;
  static constexpr int32_t kZeroPointOffset = 0;
  static constexpr int64_t kPanelStride = 2048 + 64;

  static PanelElement ToPanel(int8_t x) { return x; }
  static void CopyToPanel(PanelElement* dst, const int8_t* src, int64_t n) {
    std::memcpy(dst, src, static_cast<size_t>(n));
  }
  // CopyToPanel of round_up(n, kCopyGranule) values, in whole vectors (the caller makes sure
  // that many can be read and written).
  static constexpr int64_t kCopyGranule = 16;
  static void CopyToPanelRounded(PanelElement* dst, const int8_t* src, int64_t n) {
    for (int64_t i = 0; i < n; i += 16) vst1q_s8(dst + i, vld1q_s8(src + i));
  }
  static void FillPanel(PanelElement* dst, PanelElement value, int64_t n) {
    std::memset(dst, value, static_cast<size_t>(n));
  }

  // --- LSTM update (lstm_update.h): gemmlowp's FixedPoint raw type of 8 int16 lanes
  using Int16Lanes = int16x8_t;
  static constexpr int32_t kInt16Lanes = 8;
  static Int16Lanes LoadInt16Lanes(const int16_t* p) { return vld1q_s16(p); }
  static void StoreInt16Lanes(int16_t* p, Int16Lanes v) { vst1q_s16(p, v); }

  // --- the steps of the requantization lanes (requant_lanes.h)
  using LeftShift = int32x4_t;
  static LeftShift PrepareLeftShift(int32x4_t shift) { return Max(shift, Dup(0)); }
  static int32x4_t SaturatingShiftLeft(int32x4_t x, LeftShift left) { return vqshlq_s32(x, left); }

  using Multiplier = int32x4_t;
  static Multiplier PrepareMultiplier(int32x4_t multiplier) { return multiplier; }
  static int32x4_t SaturatingRoundingDoublingHighMul(int32x4_t x, Multiplier m) { return vqrdmulhq_s32(x, m); }

  using RightShift = int32x4_t;  // -right: vrshl shifts right by a negative amount
  static RightShift PrepareRightShift(int32x4_t shift) { return Min(shift, Dup(0)); }
  static int32x4_t RoundingDivideByPOT(int32x4_t x, RightShift negated_right) {
    // x & -right has the sign bit of x exactly when x < 0 and right > 0: then subtract 1.
    const int32x4_t fixup = vshrq_n_s32(vandq_s32(x, negated_right), 31);
    return vrshlq_s32(vqaddq_s32(x, fixup), negated_right);
  }

  // --- stores of requantized lanes
  static void Store(int8_t* dst, int32x4_t v, int32_t lanes) {
    // The values are inside [-128, 127] already: the narrowing moves only drop zero bits.
    const int16x4_t words = vmovn_s32(v);
    const int8x8_t bytes = vmovn_s16(vcombine_s16(words, words));
    int8_t staged[8];
    vst1_s8(staged, bytes);
    std::memcpy(dst, staged, static_cast<size_t>(lanes));
  }
  static void Store(int32_t* dst, int32x4_t v, int32_t lanes) {
    if (lanes == kLanes) {
      vst1q_s32(dst, v);
    } else {
      int32_t staged[4];
      vst1q_s32(staged, v);
      std::memcpy(dst, staged, sizeof(int32_t) * static_cast<size_t>(lanes));
    }
  }
};

}  // namespace
}  // namespace kestrel::kernels::optimized

#endif  // KESTREL_KERNELS_OPTIMIZED_ISA_NEON_LANES_H_
