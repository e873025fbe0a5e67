// AVX2 primitives for the optimised kernels (conv_driver.h, pool_driver.h), for x86-64 CPUs
// without AVX-512 VNNI. Compiled only into kernels_avx2.cc (-mavx2).
//
// AVX2 has no int8 dot product that is exact for every input: vpmaddubsw adds two u8 x s8
// products into a saturating int16 (255 * 127 * 2 > 32767). So the panel holds the input
// sign-extended to int16 and vpmaddwd multiplies int16 pairs into exact int32 sums (its one
// overflowing case, both pairs -32768 * -32768, cannot occur: |x| <= 128, |w| <= 127). A 16-byte
// quarter of a BLOCKED_16X4 group (4 channels x 4 depths) widens to one ymm, so every
// accumulator lane holds a channel's even or odd depth pair until the epilogue adds the two.
#ifndef KESTREL_KERNELS_OPTIMIZED_ISA_AVX2_H_
#define KESTREL_KERNELS_OPTIMIZED_ISA_AVX2_H_

#include <immintrin.h>

#include <cstddef>
#include <cstdint>
#include <cstring>

#include "kernels/optimized/gemmlowp_local.h"
#include "kernels/optimized/panel_runs.h"
#include "kernels/optimized/requant_lanes.h"

namespace kestrel::kernels::optimized {
namespace {  // internal linkage: every ISA translation unit keeps its own copy (see conv_driver.h)

// The lane operations of the requantization steps (requant_lanes.h) that are AVX2's own: masks are
// vectors of all-ones lanes.
struct Avx2Lanes {
  using Int32Vec = __m256i;
  using Mask = __m256i;

  static Mask MaskIfEqual(__m256i a, __m256i b) { return _mm256_cmpeq_epi32(a, b); }
  static Mask MaskIfGreaterThan(__m256i a, __m256i b) { return _mm256_cmpgt_epi32(a, b); }
  static bool Any(Mask m) { return _mm256_movemask_epi8(m) != 0; }
  static __m256i Select(Mask m, __m256i a, __m256i b) { return _mm256_blendv_epi8(b, a, m); }
  static __m256i IncrementWhere(Mask m, __m256i x) { return _mm256_sub_epi32(x, m); }  // m is -1 there

  static __m256i MulEvenLanes(__m256i a, __m256i b) { return _mm256_mul_epi32(a, b); }
  static __m256i Bits31To62(__m256i even, __m256i odd) {
    return _mm256_blend_epi32(_mm256_srli_epi64(even, 31), _mm256_slli_epi64(odd, 1), 0xAA);
  }
};

struct Avx2 : ComposedRequantSteps<VectorLaneOps<Avx2Lanes>> {
  // --- conv micro-kernel: one block (16 channels = 4 ymm of pair sums) x 2 pixels = 8
  // accumulators, 2 broadcasts, a widened weight quarter and a product in the 16 ymm registers
  // (3 pixels would need 17 and spill).
  static constexpr int kVectorBytes = 32;  // register width, for the vectorised pools
  using PanelElement = int16_t;
  static constexpr int32_t kZeroPointOffset = 0;
  static constexpr int32_t kTileBlocks = 1;
  static constexpr int32_t kTilePixels = 2;
  static constexpr int32_t kGroupStep = 1;            // groups per step of MultiplyAccumulate's loop
  static constexpr int64_t kPanelStride = 2048 + 32;  // elements; one cache line of slack

  static PanelElement ToPanel(int8_t x) { return x; }

  static void CopyToPanel(PanelElement* dst, const int8_t* src, int64_t n) {
    int64_t i = 0;
    for (; i + 16 <= n; i += 16) {
      const __m128i bytes = _mm_loadu_si128(reinterpret_cast<const __m128i*>(src + i));
      _mm256_storeu_si256(reinterpret_cast<__m256i*>(dst + i), _mm256_cvtepi8_epi16(bytes));
    }
    for (; i < n; ++i) dst[i] = src[i];
  }
  // CopyToPanel of round_up(n, kCopyGranule) values, in whole vectors (the caller makes sure
  // that many can be read and written).
  static constexpr int64_t kCopyGranule = 16;
  static void CopyToPanelRounded(PanelElement* dst, const int8_t* src, int64_t n) {
    for (int64_t i = 0; i < n; i += 16) {
      const __m128i bytes = _mm_loadu_si128(reinterpret_cast<const __m128i*>(src + i));
      _mm256_storeu_si256(reinterpret_cast<__m256i*>(dst + i), _mm256_cvtepi8_epi16(bytes));
    }
  }
  static void FillPanel(PanelElement* dst, PanelElement value, int64_t n) {
    const __m256i v = _mm256_set1_epi16(value);
    int64_t i = 0;
    for (; i + 16 <= n; i += 16) _mm256_storeu_si256(reinterpret_cast<__m256i*>(dst + i), v);
    for (; i < n; ++i) dst[i] = value;
  }

  // acc[(m * N + n) * 16 + lane] = (accumulate ? acc : 0) + sum over the depths k of
  //   x[n][k] * weights[m * block_bytes + (k / 4 * 16 + lane) * 4 + k % 4]
  // with pixel n's depth values x[n][k] where `source` says (panel_runs.h).
  template <int M, int N, typename PixelStride>
  static void MultiplyAccumulate(const PanelRuns<PanelElement, PixelStride>& source, const int8_t* weights,
                                 ptrdiff_t block_bytes, int32_t* acc, bool accumulate) {
    static_assert(M == 1, "one block per tile");
    (void)block_bytes;
    // sum[q][n]: channels 4q..4q+3 of pixel n, lanes (channel, depth pair) = c0 j01, c0 j23, c1 j01, ...
    __m256i sum[4][N];
#pragma GCC unroll 4
    for (int q = 0; q < 4; ++q) {
#pragma GCC unroll 4
      for (int n = 0; n < N; ++n) sum[q][n] = _mm256_setzero_si256();
    }
    const PanelElement* run = source.data;
    for (int32_t r = 0; r < source.runs; ++r, run += source.run_stride) {
      const PanelElement* panel = run;
      for (int32_t g = 0; g < source.run_groups; ++g) {
        __m256i x[N];
#pragma GCC unroll 4
        for (int n = 0; n < N; ++n) {
          int64_t four;  // depths 4g..4g+3 of pixel n as int16, repeated over the register
          std::memcpy(&four, panel + n * source.pixel_stride, sizeof(four));
          x[n] = _mm256_set1_epi64x(four);
        }
#pragma GCC unroll 4
        for (int q = 0; q < 4; ++q) {
          const __m256i w = _mm256_cvtepi8_epi16(_mm_loadu_si128(reinterpret_cast<const __m128i*>(weights + q * 16)));
#pragma GCC unroll 4
          for (int n = 0; n < N; ++n) sum[q][n] = _mm256_add_epi32(sum[q][n], _mm256_madd_epi16(w, x[n]));
        }
        weights += 64;
        panel += 4;
      }
    }
#pragma GCC unroll 4
    for (int n = 0; n < N; ++n) {
#pragma GCC unroll 2
      for (int half = 0; half < 2; ++half) {
        // hadd gives 64-bit lanes (c0 c1)(c4 c5)(c2 c3)(c6 c7) of the two quarters; reorder them.
        const __m256i pairs = _mm256_hadd_epi32(sum[2 * half][n], sum[2 * half + 1][n]);
        const __m256i channels = _mm256_permute4x64_epi64(pairs, 0xD8);
        __m256i* out = reinterpret_cast<__m256i*>(acc + n * 16 + half * 8);
        _mm256_storeu_si256(out, accumulate ? _mm256_add_epi32(channels, _mm256_loadu_si256(out)) : channels);
      }
    }
  }

  // --- LSTM update (lstm_update.h): gemmlowp's FixedPoint raw type of 8 int16 lanes (its
  // SSE4.1 specialisation, which these flags select)
  using Int16Lanes = gemmlowp::int16x8_m128i;
  static constexpr int32_t kInt16Lanes = 8;
  static Int16Lanes LoadInt16Lanes(const int16_t* p) {
    return gemmlowp::to_int16x8_m128i(_mm_loadu_si128(reinterpret_cast<const __m128i*>(p)));
  }
  static void StoreInt16Lanes(int16_t* p, Int16Lanes v) { _mm_storeu_si128(reinterpret_cast<__m128i*>(p), v.v); }

  // --- stores of requantized lanes
  static void Store(int8_t* dst, __m256i v, int32_t lanes) {
    // The values are inside [-128, 127] already: the saturating packs only narrow them.
    const __m128i words = _mm_packs_epi32(_mm256_castsi256_si128(v), _mm256_extracti128_si256(v, 1));
    const __m128i bytes = _mm_packs_epi16(words, words);
    if (lanes == kLanes) {
      _mm_storel_epi64(reinterpret_cast<__m128i*>(dst), bytes);
    } else {
      alignas(16) int8_t staged[16];
      _mm_store_si128(reinterpret_cast<__m128i*>(staged), bytes);
      std::memcpy(dst, staged, static_cast<size_t>(lanes));
    }
  }
  static void Store(int32_t* dst, __m256i v, int32_t lanes) {
    if (lanes == kLanes) {
      _mm256_storeu_si256(reinterpret_cast<__m256i*>(dst), v);
    } else {
      const __m256i lane = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
      _mm256_maskstore_epi32(dst, _mm256_cmpgt_epi32(_mm256_set1_epi32(lanes), lane), v);
    }
  }
};

}  // namespace
}  // namespace kestrel::kernels::optimized

#endif  // KESTREL_KERNELS_OPTIMIZED_ISA_AVX2_H_
