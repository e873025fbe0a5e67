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
#include "kestrel/kernels/reference.h"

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
// 32 for AVX2, 16 for NEON): the running maximum of a channel step stays in a register.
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

// out[i] = max over r < runs of first[r * stride + i], for the kBytes values i.
template <int kBytes>
inline void MaxOfRunsStep(const int8_t* first, ptrdiff_t stride, int64_t runs, int8_t* out) {
  using Bytes = typename ByteVector<kBytes>::Type;
  Bytes largest;
  std::memcpy(&largest, first, kBytes);
  for (int64_t r = 1; r < runs; ++r) {
    Bytes x;
    std::memcpy(&x, first + r * stride, kBytes);
    largest = x > largest ? x : largest;
  }
  std::memcpy(out, &largest, kBytes);
}

// The same for n values: register-wide steps, then 16 bytes, then single bytes.
template <int kBytes>
inline void MaxOfRuns(const int8_t* first, ptrdiff_t stride, int64_t runs, int64_t n, int8_t* out) {
  int64_t i = 0;
  for (; i + kBytes <= n; i += kBytes) MaxOfRunsStep<kBytes>(first + i, stride, runs, out + i);
  for (; i + 16 <= n; i += 16) MaxOfRunsStep<16>(first + i, stride, runs, out + i);
  for (; i < n; ++i) {
    int8_t largest = first[i];
    for (int64_t r = 1; r < runs; ++r) largest = first[r * stride + i] > largest ? first[r * stride + i] : largest;
    out[i] = largest;
  }
}

// The max pool runs separably (the maximum is exact in any order): for each output row, the
// maxima over its window rows of every input column it needs go into a buffer (the task's
// Workspace slot),
// then each output pixel takes the maximum over its window columns there. Each input value is
// read once per output row instead of once per window that holds it, and the loops run over
// whole rows (one run of W * C bytes for a dense input) instead of per window tap. Rows too wide
// for the buffer go in column ranges, channels in chunks of up to kMaxPoolBufferBytes /
// filter_w, so that one window's columns always fit.
constexpr int64_t kMaxPoolBufferBytes = 16 * 1024;

template <int kBytes>
void MaxPoolTask(void* context, int32_t task, int32_t thread) {
  const PoolProblem& p = *static_cast<const PoolProblem*>(context);
  const Pool2DParams& params = *p.params;
  const int64_t channels = p.output.channels;
  const int64_t chunk =
      channels < kMaxPoolBufferBytes / params.filter_w ? channels : kMaxPoolBufferBytes / params.filter_w;
  const bool dense = p.input.pixel_stride == channels && chunk == channels;
  const ptrdiff_t row_stride = ptrdiff_t{p.input.width} * p.input.pixel_stride;
  int8_t* const columns = reinterpret_cast<int8_t*>(params.workspace.TaskScratch(thread));
  const Range rows = PartOf(p.output.height, p.row_parts, task);
  for (int64_t oy = rows.begin; oy < rows.end; ++oy) {
    const Window wy = ClippedWindow(oy, params.stride_h, params.pad_top, params.filter_h, p.input.height);
    const int64_t h = wy.end - wy.begin;
    for (int64_t c0 = 0; c0 < channels; c0 += chunk) {
      const int64_t n = channels - c0 < chunk ? channels - c0 : chunk;
      for (int64_t ox_begin = 0; ox_begin < p.output.width;) {
        // Output columns [ox_begin, ox_end), whose windows span input columns [x_begin, x_end).
        const Window first = ClippedWindow(ox_begin, params.stride_w, params.pad_left, params.filter_w, p.input.width);
        const int64_t x_begin = first.begin;
        int64_t x_end = first.end;
        int64_t ox_end = ox_begin + 1;
        for (; ox_end < p.output.width; ++ox_end) {
          const int64_t end =
              ClippedWindow(ox_end, params.stride_w, params.pad_left, params.filter_w, p.input.width).end;
          if ((end - x_begin) * n > kMaxPoolBufferBytes) break;
          x_end = end;
        }
        const int8_t* first_row = InputPixel(p.input, wy.begin, x_begin) + c0;
        if (dense) {
          MaxOfRuns<kBytes>(first_row, row_stride, h, (x_end - x_begin) * channels, columns);
        } else {
          for (int64_t x = x_begin; x < x_end; ++x) {
            MaxOfRuns<kBytes>(first_row + (x - x_begin) * p.input.pixel_stride, row_stride, h, n,
                              columns + (x - x_begin) * n);
          }
        }
        for (int64_t ox = ox_begin; ox < ox_end; ++ox) {
          const Window wx = ClippedWindow(ox, params.stride_w, params.pad_left, params.filter_w, p.input.width);
          int8_t* out = p.output.data + (oy * p.output.width + ox) * p.output.pixel_stride + c0;
          MaxOfRuns<kBytes>(columns + (wx.begin - x_begin) * n, n, wx.end - wx.begin, n, out);
        }
        ox_begin = ox_end;
      }
    }
  }
}

constexpr int32_t kAverageChannelChunk = 512;

// A pool task's scratch: the max pool's column buffer (the average pool's sums are on its stack).
constexpr size_t kPoolTaskScratchBytes = kMaxPoolBufferBytes;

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

inline void AveragePoolTask(void* context, int32_t task, int32_t /*thread*/) {
  const PoolProblem& p = *static_cast<const PoolProblem*>(context);
  const Pool2DParams& params = *p.params;
  const int32_t channels = p.output.channels;
  alignas(64) int32_t sums[kAverageChannelChunk];  // 2 KB: small enough for any stack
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
  const int32_t threads = ThreadCount(params.workspace.workers, work);
  const int64_t wanted = int64_t{threads} * kTasksPerThread;
  p.row_parts = threads == 1 ? 1 : static_cast<int32_t>(output.height < wanted ? output.height : wanted);
  RunTasks(params.workspace.workers, p.row_parts, task, &p);
}

template <class Isa>
void MaxPool2D(const Pool2DParams& params, const ConstInt8View& input, const Int8View& output) {
  if (params.filter_w > kMaxPoolBufferBytes) {  // one window's columns would not fit the buffer
    reference::MaxPool2D(params, input, output);
    return;
  }
  RunPool(params, input, output, &MaxPoolTask<Isa::kVectorBytes>);
}

inline void AveragePool2D(const Pool2DParams& params, const ConstInt8View& input, const Int8View& output) {
  RunPool(params, input, output, &AveragePoolTask);
}

}  // namespace
}  // namespace kestrel::kernels::optimized

#endif  // KESTREL_KERNELS_OPTIMIZED_POOL_DRIVER_H_
