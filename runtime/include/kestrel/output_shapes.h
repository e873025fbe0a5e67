// Output sizes of the spatial operators (schema/kestrel_model.fbs). The verifier checks every
// declared shape against these, and the model writers compute shapes with them, so there is
// one definition. All arithmetic in int64: any int32 operands are safe.
#ifndef KESTREL_OUTPUT_SHAPES_H_
#define KESTREL_OUTPUT_SHAPES_H_

#include <cstdint>

namespace kestrel {

// Convolution along one axis: floor((in + pad_begin + pad_end - kernel) / stride) + 1, or 0 when
// the padded input is shorter than the kernel (or the stride is not positive).
constexpr int64_t ConvOutputSize(int64_t in, int64_t kernel, int64_t stride, int64_t pad_begin, int64_t pad_end) {
  const int64_t span = in + pad_begin + pad_end - kernel;
  return (span < 0 || stride < 1) ? 0 : span / stride + 1;
}

// Pooling along one axis, as PyTorch: floor (or ceil with ceil_mode) of
// (in + pad_begin + pad_end - filter) / stride, plus one; with ceil_mode a last window that would
// start past the input and its leading padding (at or beyond in + pad_begin) is dropped.
constexpr int64_t PoolOutputSize(int64_t in, int64_t filter, int64_t stride, int64_t pad_begin, int64_t pad_end,
                                 bool ceil_mode) {
  const int64_t span = in + pad_begin + pad_end - filter;
  if (span < 0 || stride < 1) return 0;
  int64_t out = (ceil_mode ? span + stride - 1 : span) / stride + 1;
  if (ceil_mode && (out - 1) * stride >= in + pad_begin) --out;
  return out;
}

}  // namespace kestrel

#endif  // KESTREL_OUTPUT_SHAPES_H_
