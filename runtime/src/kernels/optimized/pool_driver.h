// Optimised max and average pooling (docs/integer-arithmetic.md, "Pools"), written once as loops
// over contiguous channels that the compiler vectorises with each ISA file's flags (vpmaxsb,
// smax, widening adds), and split over output rows across the caller's threads. Included only
// by the kernels_*.cc files; internal linkage for the reason given in conv_driver.h.
#ifndef KESTREL_KERNELS_OPTIMIZED_POOL_DRIVER_H_
#define KESTREL_KERNELS_OPTIMIZED_POOL_DRIVER_H_

#include <cstddef>
#include <cstdint>
#include <cstring>

#include "kernels/optimized/parallel.h"
#include "kestrel/kernels/kernel_types.h"

namespace kestrel::kernels::optimized {
namespace {  // internal linkage: every ISA translation unit keeps its own copy (see conv_driver.h)

struct PoolProblem {
  const Pool2DParams* params = nullptr;
  ConstInt8View input;
  Int8View output;
  int32_t row_parts = 1;
};

// The input rows (or columns) [begin, end) under output index o, clipped to the input.
struct Window {
  int64_t begin;
  int64_t end;
};
inline Window ClippedWindow(int64_t o, int32_t stride, int32_t pad, int32_t filter, int32_t size) {
  const int64_t start = o * stride - pad;
  const int64_t stop = start + filter;
  return Window{start < 0 ? 0 : start, stop > size ? size : stop};
}

inline const int8_t* InputPixel(const ConstInt8View& v, int64_t y, int64_t x) {
  return v.data + (y * v.width + x) * v.pixel_stride;
}

// The max pool works on GCC vector types of the ISA's register width (kBytes = 64 for AVX-512,
// 32 for AVX2, 16 for NEON): the running maximum of a channel step stays in a register across
// the whole window.
template <int kBytes>
struct ByteVector;
template <>
struct ByteVector<64> {
  typedef int8_t Type __attribute__((vector_size(64)));
};
template <>
struct ByteVector<32> {
  typedef int8_t Type __attribute__((vector_size(32)));
};
template <>
struct ByteVector<16> {
  typedef int8_t Type __attribute__((vector_size(16)));
};

// out[i] = max(start[i], base[offsets[t] + i] for t < taps) for the kBytes channels; `start`
// may be `out`.
template <int kBytes>
inline void MaxOverWindow(const int8_t* start, const int8_t* base, const ptrdiff_t* offsets, int32_t taps,
                          int8_t* out) {
  using Bytes = typename ByteVector<kBytes>::Type;
  Bytes largest;
  std::memcpy(&largest, start, kBytes);
  for (int32_t t = 0; t < taps; ++t) {
    Bytes x;
    std::memcpy(&x, base + offsets[t], kBytes);
    largest = x > largest ? x : largest;
  }
  std::memcpy(out, &largest, kBytes);
}

// The same for n channels: register-wide steps, then 16 bytes, then single bytes.
template <int kBytes>
inline void MaxOverWindowChannels(const int8_t* start, const int8_t* base, const ptrdiff_t* offsets, int32_t taps,
                                  int32_t n, int8_t* out) {
  int32_t c = 0;
  for (; c + kBytes <= n; c += kBytes) MaxOverWindow<kBytes>(start + c, base + c, offsets, taps, out + c);
  for (; c + 16 <= n; c += 16) MaxOverWindow<16>(start + c, base + c, offsets, taps, out + c);
  for (; c < n; ++c) {
    int8_t largest = start[c];
    for (int32_t t = 0; t < taps; ++t) {
      const int8_t v = base[offsets[t] + c];
      largest = v > largest ? v : largest;
    }
    out[c] = largest;
  }
}

// Window pixels visited per pass (their offsets live on the stack); larger windows take several
// passes, each starting from the maximum so far.
constexpr int32_t kMaxWindowTaps = 256;

// Offsets from a window's first pixel of its taps [first, first + n), taps numbered row by row
// (tap 0 is the first pixel itself) in a window w pixels wide.
inline void TapOffsets(int64_t first, int64_t n, int64_t w, ptrdiff_t row_stride, ptrdiff_t pixel_stride,
                       ptrdiff_t* offsets) {
  for (int64_t t = 0; t < n; ++t) {
    const int64_t tap = first + t;
    offsets[t] = (tap / w) * row_stride + (tap % w) * pixel_stride;
  }
}

template <int kBytes>
void MaxPoolTask(void* context, int32_t task) {
  const PoolProblem& p = *static_cast<const PoolProblem*>(context);
  const Pool2DParams& params = *p.params;
  const int32_t channels = p.output.channels;
  const Range rows = PartOf(p.output.height, p.row_parts, task);
  const ptrdiff_t row_stride = ptrdiff_t{p.input.width} * p.input.pixel_stride;
  // The taps' offsets depend only on the clipped window's size, the same for every pixel away
  // from the borders: when one pass covers the window they are kept for the next pixel.
  ptrdiff_t offsets[kMaxWindowTaps];
  int64_t kept_h = -1, kept_w = -1;
  for (int64_t oy = rows.begin; oy < rows.end; ++oy) {
    const Window wy = ClippedWindow(oy, params.stride_h, params.pad_top, params.filter_h, p.input.height);
    const int64_t h = wy.end - wy.begin;
    for (int64_t ox = 0; ox < p.output.width; ++ox) {
      const Window wx = ClippedWindow(ox, params.stride_w, params.pad_left, params.filter_w, p.input.width);
      const int64_t w = wx.end - wx.begin;
      int8_t* out = p.output.data + (oy * p.output.width + ox) * p.output.pixel_stride;
      // Every window holds at least one input (reference.h): its first pixel starts the maximum
      // and the other taps follow, at most kMaxWindowTaps per pass, each pass starting from the
      // maximum so far.
      const int8_t* first = InputPixel(p.input, wy.begin, wx.begin);
      const int64_t taps = h * w - 1;
      const bool one_pass = taps <= kMaxWindowTaps;
      for (int64_t done = 0;;) {
        const int64_t n = taps - done < kMaxWindowTaps ? taps - done : kMaxWindowTaps;
        if (!one_pass || h != kept_h || w != kept_w) {
          TapOffsets(done + 1, n, w, row_stride, p.input.pixel_stride, offsets);
        }
        MaxOverWindowChannels<kBytes>(done == 0 ? first : out, first, offsets, static_cast<int32_t>(n), channels, out);
        done += n;
        if (done >= taps) break;
      }
      kept_h = one_pass ? h : -1;
      kept_w = one_pass ? w : -1;
    }
  }
}

constexpr int32_t kAverageChannelChunk = 512;

inline void AddInto(int32_t* __restrict sums, const int8_t* __restrict in, int32_t n) {
  for (int32_t i = 0; i < n; ++i) sums[i] += in[i];
}

// round(sum / count), ties away from zero: (sum +- floor(count / 2)) / count with C++'s truncating
// division, done in double so that it vectorises. It is exact: |sum| <= 128 count, so the
// quotient q has |q| <= 129 and its double rounding error is below 2^-45, while a quotient that
// is not an integer lies at least 1 / count >= 2^-23 away from one (count <= 2^23).
inline void DivideRounded(int8_t* __restrict out, const int32_t* __restrict sums, int32_t n, int32_t count) {
  const int32_t half = count / 2;
  const double divisor = count;
  for (int32_t i = 0; i < n; ++i) {
    const int32_t s = sums[i] >= 0 ? sums[i] + half : sums[i] - half;
    out[i] = static_cast<int8_t>(static_cast<int32_t>(static_cast<double>(s) / divisor));
  }
}

inline void AveragePoolTask(void* context, int32_t task) {
  const PoolProblem& p = *static_cast<const PoolProblem*>(context);
  const Pool2DParams& params = *p.params;
  const int32_t channels = p.output.channels;
  alignas(64) int32_t sums[kAverageChannelChunk];
  const Range rows = PartOf(p.output.height, p.row_parts, task);
  for (int64_t oy = rows.begin; oy < rows.end; ++oy) {
    const Window wy = ClippedWindow(oy, params.stride_h, params.pad_top, params.filter_h, p.input.height);
    for (int64_t ox = 0; ox < p.output.width; ++ox) {
      const Window wx = ClippedWindow(ox, params.stride_w, params.pad_left, params.filter_w, p.input.width);
      const int32_t count = static_cast<int32_t>((wy.end - wy.begin) * (wx.end - wx.begin));
      int8_t* out = p.output.data + (oy * p.output.width + ox) * p.output.pixel_stride;
      for (int32_t c0 = 0; c0 < channels; c0 += kAverageChannelChunk) {
        const int32_t n = channels - c0 < kAverageChannelChunk ? channels - c0 : kAverageChannelChunk;
        std::memset(sums, 0, sizeof(int32_t) * static_cast<size_t>(n));
        for (int64_t iy = wy.begin; iy < wy.end; ++iy) {
          for (int64_t ix = wx.begin; ix < wx.end; ++ix) AddInto(sums, InputPixel(p.input, iy, ix) + c0, n);
        }
        DivideRounded(out + c0, sums, n, count);
      }
    }
  }
}

inline void RunPool(const Pool2DParams& params, const ConstInt8View& input, const Int8View& output,
                    WorkerPool::Task task) {
  PoolProblem p;
  p.params = &params;
  p.input = input;
  p.output = output;
  const int64_t work = int64_t{output.height} * output.width * output.channels * params.filter_h * params.filter_w;
  const int32_t threads = ThreadCount(params.workers, work);
  const int64_t wanted = int64_t{threads} * kTasksPerThread;
  p.row_parts = threads == 1 ? 1 : static_cast<int32_t>(output.height < wanted ? output.height : wanted);
  RunTasks(params.workers, p.row_parts, task, &p);
}

template <class Isa>
void MaxPool2D(const Pool2DParams& params, const ConstInt8View& input, const Int8View& output) {
  RunPool(params, input, output, &MaxPoolTask<Isa::kVectorBytes>);
}

inline void AveragePool2D(const Pool2DParams& params, const ConstInt8View& input, const Int8View& output) {
  RunPool(params, input, output, &AveragePoolTask);
}

}  // namespace
}  // namespace kestrel::kernels::optimized

#endif  // KESTREL_KERNELS_OPTIMIZED_POOL_DRIVER_H_
