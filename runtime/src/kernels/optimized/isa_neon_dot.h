// NEON dot-product (ARMv8.2 DotProd) micro-kernel. Compiled only into kernels_neon_dot.cc
// (-march=armv8.2-a+dotprod); select.cc uses it where the CPU has the extension.
//
// sdot by element: one sdot adds 4 signed byte products into each int32 lane, and its lane index
// picks which 4-byte group of the second register is used, so one 16-byte load of a pixel's panel
// row serves 4 groups. A group's 64 weight bytes are 4 registers of 4 channels each.
#ifndef KESTREL_KERNELS_OPTIMIZED_ISA_NEON_DOT_H_
#define KESTREL_KERNELS_OPTIMIZED_ISA_NEON_DOT_H_

#include <arm_neon.h>

#include <cstddef>
#include <cstdint>

#include "kernels/optimized/isa_neon_lanes.h"

namespace kestrel::kernels::optimized {
namespace {  // internal linkage: every ISA translation unit keeps its own copy (see conv_driver.h)

struct NeonDot : NeonLanes {
  // One block (4 registers) x 4 pixels: 16 accumulators, 4 panel registers, weights streaming.
  static constexpr int32_t kTileBlocks = 1;
  static constexpr int32_t kTilePixels = 4;

  // Steps 4 groups at a time (kGroupStep): a panel's run_groups is rounded up to a multiple of 4,
  // which reads only zero weights (BLOCKED_16X4 pads every block to a multiple of 4 groups)
  // against the zeros FillPanelRow leaves after the depths it fills; the driver's direct path
  // runs only where every run is a multiple of 4 groups. Otherwise acc as in isa_avx512_vnni.h.
  static constexpr int32_t kGroupStep = 4;
  template <int M, int N, typename PixelStride>
  static void MultiplyAccumulate(const PanelRuns<PanelElement, PixelStride>& source, const int8_t* weights,
                                 ptrdiff_t block_bytes, int32_t* acc, bool accumulate) {
    static_assert(M == 1, "one block per tile");
    (void)block_bytes;
    int32x4_t sum[4][N];
#pragma GCC unroll 4
    for (int q = 0; q < 4; ++q) {
#pragma GCC unroll 4
      for (int n = 0; n < N; ++n) sum[q][n] = vdupq_n_s32(0);
    }
    const PanelElement* run = source.data;
    for (int32_t r = 0; r < source.runs; ++r, run += source.run_stride) {
      const PanelElement* panel = run;
      for (int32_t g = 0; g < source.run_groups; g += 4) {
        int8x16_t x[N];
#pragma GCC unroll 4
        for (int n = 0; n < N; ++n) x[n] = vld1q_s8(panel + n * source.pixel_stride);
          // The lane argument of vdotq_laneq_s32 must be a constant: the 4 groups are spelled out.
#define KESTREL_DOT_GROUP(lane)                                                                                \
  _Pragma("GCC unroll 4") for (int q = 0; q < 4; ++q) {                                                        \
    const int8x16_t w = vld1q_s8(weights + (lane)*64 + q * 16);                                                \
    _Pragma("GCC unroll 4") for (int n = 0; n < N; ++n) sum[q][n] = vdotq_laneq_s32(sum[q][n], w, x[n], lane); \
  }
        KESTREL_DOT_GROUP(0)
        KESTREL_DOT_GROUP(1)
        KESTREL_DOT_GROUP(2)
        KESTREL_DOT_GROUP(3)
#undef KESTREL_DOT_GROUP
        weights += 4 * 64;
        panel += 16;
      }
    }
#pragma GCC unroll 4
    for (int n = 0; n < N; ++n) {
#pragma GCC unroll 4
      for (int q = 0; q < 4; ++q) {
        int32_t* out = acc + n * 16 + q * 4;
        vst1q_s32(out, accumulate ? vaddq_s32(sum[q][n], vld1q_s32(out)) : sum[q][n]);
      }
    }
  }
};

}  // namespace
}  // namespace kestrel::kernels::optimized

#endif  // KESTREL_KERNELS_OPTIMIZED_ISA_NEON_DOT_H_
