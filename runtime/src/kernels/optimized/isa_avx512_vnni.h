// AVX-512 VNNI primitives for the optimised kernels (conv_driver.h, pool_driver.h). Compiled
// only into kernels_avx512_vnni.cc (-mavx512f -mavx512bw -mavx512vl -mavx512vnni).
//
// vpdpbusd multiplies unsigned bytes by signed bytes and adds groups of 4 into int32 lanes,
// without any intermediate saturation. The panel holds x + 128 = x ^ 0x80 (uint8), the weights
// are the signed BLOCKED_16X4 bytes, and kZeroPointOffset = 128 folds the shift back out.
#ifndef KESTREL_KERNELS_OPTIMIZED_ISA_AVX512_VNNI_H_
#define KESTREL_KERNELS_OPTIMIZED_ISA_AVX512_VNNI_H_

// GCC 12 warns inside its own AVX-512 headers (the `__Y = __Y` idiom of _mm512_undefined_*,
// GCC bug 105593); the pragma covers the header text, where the warning is located. Clang
// has no such warning (and -Werror refuses the unknown name).
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#endif
#include <immintrin.h>
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic pop
#endif

#include <cstddef>
#include <cstdint>
#include <cstring>

#include "kernels/optimized/gemmlowp_local.h"
#include "kernels/optimized/panel_runs.h"
#include "kernels/optimized/requant_lanes.h"

namespace kestrel::kernels::optimized {
namespace {  // internal linkage: every ISA translation unit keeps its own copy (see conv_driver.h)

// The lane operations of the requantization steps (requant_lanes.h) that are AVX-512's own: masks
// are mask registers.
struct Avx512Lanes {
  using Int32Vec = __m512i;
  using Mask = __mmask16;

  static Mask MaskIfEqual(__m512i a, __m512i b) { return _mm512_cmpeq_epi32_mask(a, b); }
  static Mask MaskIfGreaterThan(__m512i a, __m512i b) { return _mm512_cmpgt_epi32_mask(a, b); }
  static bool Any(Mask m) { return m != 0; }
  static __m512i Select(Mask m, __m512i a, __m512i b) { return _mm512_mask_blend_epi32(m, b, a); }
  static __m512i IncrementWhere(Mask m, __m512i x) { return _mm512_mask_add_epi32(x, m, x, _mm512_set1_epi32(1)); }

  static __m512i MulEvenLanes(__m512i a, __m512i b) { return _mm512_mul_epi32(a, b); }
  static __m512i Bits31To62(__m512i even, __m512i odd) {
    return _mm512_mask_blend_epi32(0xAAAA, _mm512_srli_epi64(even, 31), _mm512_slli_epi64(odd, 1));
  }
};

struct Avx512Vnni : ComposedRequantSteps<VectorLaneOps<Avx512Lanes>> {
  // --- conv micro-kernel: tiles of up to 4 blocks (64 channels) x 6 pixels = 24 accumulators,
  // plus 4 weight registers and a broadcast; 4 + 6 loads per 24 vpdpbusd.
  static constexpr int kVectorBytes = 64;  // register width, for the vectorised pools
  using PanelElement = uint8_t;
  static constexpr int32_t kZeroPointOffset = 128;
  static constexpr int32_t kTileBlocks = 4;
  static constexpr int32_t kTilePixels = 6;
  static constexpr int32_t kGroupStep = 1;  // groups per step of MultiplyAccumulate's loop
  // 2048 depth values plus one cache line, so that the 6 rows do not all map to the same L1 sets.
  static constexpr int64_t kPanelStride = 2048 + 192 + 16;

  static PanelElement ToPanel(int8_t x) { return static_cast<uint8_t>(static_cast<uint8_t>(x) ^ 0x80u); }

  static __mmask64 FirstBytes(int64_t n) { return n >= 64 ? ~__mmask64{0} : (__mmask64{1} << n) - 1; }

  static void CopyToPanel(PanelElement* dst, const int8_t* src, int64_t n) {
    const __m512i flip = _mm512_set1_epi8(static_cast<char>(0x80));
    int64_t i = 0;
    for (; i + 64 <= n; i += 64) {
      _mm512_storeu_si512(dst + i, _mm512_xor_si512(_mm512_loadu_si512(src + i), flip));
    }
    if (i < n) {
      const __mmask64 mask = FirstBytes(n - i);
      _mm512_mask_storeu_epi8(dst + i, mask, _mm512_xor_si512(_mm512_maskz_loadu_epi8(mask, src + i), flip));
    }
  }
  // CopyToPanel of round_up(n, kCopyGranule) values, in whole vectors (the caller makes sure
  // that many can be read and written).
  static constexpr int64_t kCopyGranule = 32;
  static void CopyToPanelRounded(PanelElement* dst, const int8_t* src, int64_t n) {
    const __m256i flip = _mm256_set1_epi8(static_cast<char>(0x80));
    for (int64_t i = 0; i < n; i += 32) {
      const __m256i x = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(src + i));
      _mm256_storeu_si256(reinterpret_cast<__m256i*>(dst + i), _mm256_xor_si256(x, flip));
    }
  }
  static void FillPanel(PanelElement* dst, PanelElement value, int64_t n) {
    const __m512i v = _mm512_set1_epi8(static_cast<char>(value));
    int64_t i = 0;
    for (; i + 64 <= n; i += 64) _mm512_storeu_si512(dst + i, v);
    if (i < n) _mm512_mask_storeu_epi8(dst + i, FirstBytes(n - i), v);
  }

  // acc[(m * N + n) * 16 + lane] = (accumulate ? acc : 0) + sum over the depths k of
  //   x[n][k] * weights[m * block_bytes + (k / 4 * 16 + lane) * 4 + k % 4]
  // with pixel n's depth values x[n][k] where `source` says (panel_runs.h).
  template <int M, int N, typename PixelStride>
  static void MultiplyAccumulate(const PanelRuns<PanelElement, PixelStride>& source, const int8_t* weights,
                                 ptrdiff_t block_bytes, int32_t* acc, bool accumulate) {
    __m512i sum[M][N];
#pragma GCC unroll 4
    for (int m = 0; m < M; ++m) {
#pragma GCC unroll 8
      for (int n = 0; n < N; ++n) sum[m][n] = _mm512_setzero_si512();
    }
    const PanelElement* run = source.data;
    for (int32_t r = 0; r < source.runs; ++r, run += source.run_stride) {
      const PanelElement* panel = run;
      for (int32_t g = 0; g < source.run_groups; ++g) {
        __m512i w[M];
#pragma GCC unroll 4
        for (int m = 0; m < M; ++m) w[m] = _mm512_loadu_si512(weights + m * block_bytes);
#pragma GCC unroll 8
        for (int n = 0; n < N; ++n) {
          int32_t four;
          std::memcpy(&four, panel + n * source.pixel_stride, sizeof(four));
          const __m512i x = _mm512_set1_epi32(four);
#pragma GCC unroll 4
          for (int m = 0; m < M; ++m) sum[m][n] = _mm512_dpbusd_epi32(sum[m][n], x, w[m]);
        }
        weights += 64;
        panel += 4;
      }
    }
#pragma GCC unroll 4
    for (int m = 0; m < M; ++m) {
#pragma GCC unroll 8
      for (int n = 0; n < N; ++n) {
        int32_t* out = acc + (m * N + n) * 16;
        const __m512i total = accumulate ? _mm512_add_epi32(sum[m][n], _mm512_loadu_si512(out)) : sum[m][n];
        _mm512_storeu_si512(out, total);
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

  // --- the one-rounding form of requantization (requant_lanes.h, HasOneRounding): the same
  // value as the general form, with one rounding instead of two, for int8 outputs where every
  // lane shifts right by e = 1..23. SRDHM gives h = floor((P + 2^30) / 2^31), P = x * multiplier
  // in int64; RDBPOT then gives r = floor((h + 2^(e-1) - [h < 0]) / 2^e) (ties away from zero).
  // As floor((floor(a / b) + c) / d) = floor((a + c b) / (b d)) for integers a, c and b, d > 0,
  //   r + zp = floor((P + 2^30 + (1 + 2 zp) 2^(30+e) - [h < 0] 2^31) / 2^(31+e)),
  // one int64 sum and one arithmetic shift. [h < 0] is [P < -2^30]; the code takes [P < 0], which
  // differs only where -2^30 <= P < 0: there h = 0, r = 0, and the numerator lies in
  // [zp 2^(31+e), (zp + 1) 2^(31+e)) as e >= 1, so the result is zp either way. |P| <= 2^62 and
  // |offset| < 2^61 + 2^31 for e <= 23: no overflow. (x = multiplier = INT32_MIN, where SRDHM
  // saturates to 2^31 - 1 and P / 2^31 is 2^31, rounds to 2^(31-e) both ways.) The odd lanes shift
  // by e - 1 only, which leaves floor(V / 2^(31+e)) in their 64-bit lane's upper half.
  static constexpr int32_t kMaxOneRoundingRight = 23;  // the int64 sum cannot overflow up to it
  struct OneRounding {
    __m512i multiplier, multiplier_odd, offset_even, offset_odd, shift_even, shift_odd;
    __m512i low, high;  // the output bounds themselves
    bool clamp;         // the int8 store's saturation does not already apply them
  };

  static bool PrepareOneRounding(const int32_t* multiplier, const int32_t* shift, int32_t zero_point, int32_t low,
                                 int32_t high, OneRounding* q) {
    const __m512i s = Load(shift);
    // -23 <= s <= -1 exactly when s + 23, as unsigned, is at most 22.
    if (_mm512_cmple_epu32_mask(Add(s, Dup(kMaxOneRoundingRight)), Dup(kMaxOneRoundingRight - 1)) != 0xFFFF) {
      return false;
    }
    q->multiplier = Load(multiplier);
    q->multiplier_odd = OddLanesToEven(q->multiplier);
    // right = -s, as the 64-bit lanes of the even and of the odd int32 lanes.
    const __m512i right = Sub(Dup(0), s);
    const __m512i right_even = And(right, Dup64(0xFFFFFFFF));
    const __m512i right_odd = OddLanesToEven(right);
    // offset = 2^30 + (1 + 2 zp) 2^(30 + right)
    const __m512i scaled = Dup64((1 + 2 * int64_t{zero_point}) * (int64_t{1} << 30));
    const __m512i nudge = Dup64(int64_t{1} << 30);
    q->offset_even = Add64(_mm512_sllv_epi64(scaled, right_even), nudge);
    q->offset_odd = Add64(_mm512_sllv_epi64(scaled, right_odd), nudge);
    q->shift_even = Add64(right_even, Dup64(31));
    q->shift_odd = _mm512_sub_epi64(right_odd, Dup64(1));
    // An int8 output's bounds lie in [-128, 127]: the sums do not overflow.
    q->low = Dup(low + zero_point);
    q->high = Dup(high + zero_point);
    q->clamp = low + zero_point > -128 || high + zero_point < 127;
    return true;
  }

  static __m512i RequantizeOnce(__m512i x, const OneRounding& q) {
    const __m512i zero = _mm512_setzero_si512();
    const __m512i bit31 = Dup64(int64_t{1} << 31);
    const __m512i even = MulEvenLanes(x, q.multiplier);
    const __m512i odd = MulEvenLanes(OddLanesToEven(x), q.multiplier_odd);
    __m512i sum_even = Add64(even, q.offset_even);
    __m512i sum_odd = Add64(odd, q.offset_odd);
    sum_even = _mm512_mask_sub_epi64(sum_even, _mm512_cmplt_epi64_mask(even, zero), sum_even, bit31);
    sum_odd = _mm512_mask_sub_epi64(sum_odd, _mm512_cmplt_epi64_mask(odd, zero), sum_odd, bit31);
    __m512i result = _mm512_mask_blend_epi32(0xAAAA, _mm512_srav_epi64(sum_even, q.shift_even),
                                             _mm512_srav_epi64(sum_odd, q.shift_odd));
    if (q.clamp) result = Min(Max(result, q.low), q.high);
    return result;
  }

  // --- stores of requantized lanes
  static void Store(int8_t* dst, __m512i v, int32_t lanes) {
    // Saturating (RequantizeOnce may leave the clamp to it), into a register, then a plain store
    // where all lanes go: vpmovsdb's masked store form is much slower
    // (docs/results/benchmark/README.md).
    const __m128i bytes = _mm512_cvtsepi32_epi8(v);
    if (lanes == kLanes) {
      _mm_storeu_si128(reinterpret_cast<__m128i*>(dst), bytes);
    } else {
      _mm_mask_storeu_epi8(dst, static_cast<__mmask16>((uint32_t{1} << lanes) - 1), bytes);
    }
  }
  static void Store(int32_t* dst, __m512i v, int32_t lanes) {
    _mm512_mask_storeu_epi32(dst, static_cast<__mmask16>((uint32_t{1} << lanes) - 1), v);
  }
};

}  // namespace
}  // namespace kestrel::kernels::optimized

#endif  // KESTREL_KERNELS_OPTIMIZED_ISA_AVX512_VNNI_H_
