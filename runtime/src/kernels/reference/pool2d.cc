// Reference max and average pooling (docs/integer-arithmetic.md, "Pools").
#include <cstdint>

#include "kernels/reference/pixel.h"
#include "kestrel/kernels/reference.h"

namespace kestrel::kernels::reference {
namespace {

// The input rows (or columns) [begin, end) under output index `o`: the filter window
// o * stride - pad .. + filter - 1, clipped to the input's `size` samples.
struct Window {
  int32_t begin;
  int32_t end;
};

Window ClippedWindow(int32_t o, int32_t stride, int32_t pad, int32_t filter, int32_t size) {
  const int64_t start = int64_t{o} * stride - pad;
  const int64_t stop = start + filter;
  return Window{static_cast<int32_t>(start < 0 ? 0 : start), static_cast<int32_t>(stop > size ? size : stop)};
}

}  // namespace

void MaxPool2D(const Pool2DParams& params, const ConstInt8View& input, const Int8View& output) {
  for (int32_t oy = 0; oy < output.height; ++oy) {
    const Window rows = ClippedWindow(oy, params.stride_h, params.pad_top, params.filter_h, input.height);
    for (int32_t ox = 0; ox < output.width; ++ox) {
      const Window cols = ClippedWindow(ox, params.stride_w, params.pad_left, params.filter_w, input.width);
      int8_t* out = PixelAt(output, oy, ox);
      for (int32_t c = 0; c < output.channels; ++c) {
        int8_t largest = INT8_MIN;
        for (int32_t iy = rows.begin; iy < rows.end; ++iy) {
          for (int32_t ix = cols.begin; ix < cols.end; ++ix) {
            const int8_t value = PixelAt(input, iy, ix)[c];
            if (value > largest) largest = value;
          }
        }
        out[c] = largest;
      }
    }
  }
}

// out = round(sum / count) with ties away from zero, count = the window's real inputs:
// (sum + count / 2) / count for sum >= 0, (sum - count / 2) / count below (C++ division
// truncates, which makes both halves round away from zero). The mean of int8 values is int8.
void AveragePool2D(const Pool2DParams& params, const ConstInt8View& input, const Int8View& output) {
  for (int32_t oy = 0; oy < output.height; ++oy) {
    const Window rows = ClippedWindow(oy, params.stride_h, params.pad_top, params.filter_h, input.height);
    for (int32_t ox = 0; ox < output.width; ++ox) {
      const Window cols = ClippedWindow(ox, params.stride_w, params.pad_left, params.filter_w, input.width);
      const int32_t count = (rows.end - rows.begin) * (cols.end - cols.begin);
      int8_t* out = PixelAt(output, oy, ox);
      for (int32_t c = 0; c < output.channels; ++c) {
        int32_t sum = 0;
        for (int32_t iy = rows.begin; iy < rows.end; ++iy) {
          for (int32_t ix = cols.begin; ix < cols.end; ++ix) sum += PixelAt(input, iy, ix)[c];
        }
        const int32_t half = count / 2;
        out[c] = static_cast<int8_t>(sum >= 0 ? (sum + half) / count : (sum - half) / count);
      }
    }
  }
}

}  // namespace kestrel::kernels::reference
