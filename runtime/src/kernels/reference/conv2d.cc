// Reference 2D convolution (docs/integer-arithmetic.md, "Conv 2D").
#include <cstdint>

#include "kernels/reference/pixel.h"
#include "kestrel/kernels/reference.h"
#include "kestrel/kernels/requantize.h"

namespace kestrel::kernels::reference {

// out[oy, ox, o] = requant(bias[o] + sum over taps (iy, ix, i) inside the input of
//                  (in[iy, ix, i] - input_zero_point) * filter[o, ky, kx, i], o)
// with iy = oy * stride_h - pad_top + ky and ix = ox * stride_w - pad_left + kx. Positions are
// int64 so no stride or pad can overflow them.
void Conv2D(const Conv2DParams& params, const ConstInt8View& input, const ConvFilter& filter, const Int8View& output) {
  const ptrdiff_t filter_row = ptrdiff_t{filter.kernel_w} * filter.in_channels;
  const ptrdiff_t filter_size = filter_row * filter.kernel_h;
  for (int32_t oy = 0; oy < output.height; ++oy) {
    const int64_t in_y0 = int64_t{oy} * params.stride_h - params.pad_top;
    for (int32_t ox = 0; ox < output.width; ++ox) {
      const int64_t in_x0 = int64_t{ox} * params.stride_w - params.pad_left;
      int8_t* out = PixelAt(output, oy, ox);
      for (int32_t o = 0; o < filter.out_channels; ++o) {
        int32_t acc = filter.bias[o];
        for (int32_t ky = 0; ky < filter.kernel_h; ++ky) {
          const int64_t iy = in_y0 + ky;
          if (iy < 0 || iy >= input.height) continue;
          for (int32_t kx = 0; kx < filter.kernel_w; ++kx) {
            const int64_t ix = in_x0 + kx;
            if (ix < 0 || ix >= input.width) continue;
            const int8_t* in = PixelAt(input, static_cast<int32_t>(iy), static_cast<int32_t>(ix));
            const int8_t* w = filter.data + o * filter_size + ky * filter_row + ptrdiff_t{kx} * filter.in_channels;
            for (int32_t i = 0; i < filter.in_channels; ++i) {
              acc += (int32_t{in[i]} - params.input_zero_point) * w[i];
            }
          }
        }
        out[o] = static_cast<int8_t>(Requantize(acc, params.requant, o));
      }
    }
  }
}

}  // namespace kestrel::kernels::reference
