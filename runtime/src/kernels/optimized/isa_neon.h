// Plain NEON (every AArch64 CPU) micro-kernel. Compiled only into kernels_neon.cc.
//
// Without a dot product: smull multiplies 8 signed bytes into exact int16 products (|x w| <=
// 128 * 127) and sadalp adds their neighbouring pairs into int32 lanes. A 16-byte quarter of a
// BLOCKED_16X4 group (4 channels x 4 depths) times the pixel's 4 depths repeated gives two int32x4
// accumulators of (channel, depth pair) partial sums, added pairwise in the epilogue.
#ifndef KESTREL_KERNELS_OPTIMIZED_ISA_NEON_H_
#define KESTREL_KERNELS_OPTIMIZED_ISA_NEON_H_

#include <arm_neon.h>

#include <cstddef>
#include <cstdint>
#include <cstring>

#include "kernels/optimized/isa_neon_lanes.h"

namespace kestrel::kernels::optimized {
namespace {  // internal linkage: every ISA translation unit keeps its own copy (see conv_driver.h)

struct Neon : NeonLanes {
  // One block (8 accumulators of pair sums per pixel) x 2 pixels: 16 accumulators, 4 weight
  // quarters, 2 broadcasts and the products in the 32 registers.
  static constexpr int32_t kTileBlocks = 1;
  static constexpr int32_t kTilePixels = 2;
  static constexpr int32_t kGroupStep = 1;  // groups per step of MultiplyAccumulate's loop

  // acc as in isa_avx512_vnni.h's MultiplyAccumulate, from the depth values `source` points at.
  template <int M, int N, typename PixelStride>
  static void MultiplyAccumulate(const PanelRuns<PanelElement, PixelStride>& source, const int8_t* weights,
                                 ptrdiff_t block_bytes, int32_t* acc, bool accumulate) {
    static_assert(M == 1, "one block per tile");
    (void)block_bytes;
    // sum[h][n]: channel pair h (channels 2h, 2h + 1) of pixel n, lanes c j01, c j23, c' j01, c' j23.
    int32x4_t sum[8][N];
#pragma GCC unroll 8
    for (int h = 0; h < 8; ++h) {
#pragma GCC unroll 4
      for (int n = 0; n < N; ++n) sum[h][n] = vdupq_n_s32(0);
    }
    const PanelElement* run = source.data;
    for (int32_t r = 0; r < source.runs; ++r, run += source.run_stride) {
      const PanelElement* panel = run;
      for (int32_t g = 0; g < source.run_groups; ++g) {
        int8x8_t x[N];
#pragma GCC unroll 4
        for (int n = 0; n < N; ++n) {
          int32_t four;
          std::memcpy(&four, panel + n * source.pixel_stride, sizeof(four));
          x[n] = vreinterpret_s8_s32(vdup_n_s32(four));
        }
#pragma GCC unroll 4
        for (int q = 0; q < 4; ++q) {
          const int8x16_t w = vld1q_s8(weights + q * 16);
#pragma GCC unroll 4
          for (int n = 0; n < N; ++n) {
            sum[2 * q][n] = vpadalq_s16(sum[2 * q][n], vmull_s8(vget_low_s8(w), x[n]));
            sum[2 * q + 1][n] = vpadalq_s16(sum[2 * q + 1][n], vmull_s8(vget_high_s8(w), x[n]));
          }
        }
        weights += 64;
        panel += 4;
      }
    }
#pragma GCC unroll 4
    for (int n = 0; n < N; ++n) {
#pragma GCC unroll 4
      for (int q = 0; q < 4; ++q) {
        const int32x4_t channels = vpaddq_s32(sum[2 * q][n], sum[2 * q + 1][n]);
        int32_t* out = acc + n * 16 + q * 4;
        vst1q_s32(out, accumulate ? vaddq_s32(channels, vld1q_s32(out)) : channels);
      }
    }
  }
};

}  // namespace
}  // namespace kestrel::kernels::optimized

#endif  // KESTREL_KERNELS_OPTIMIZED_ISA_NEON_H_
