#include "ops/requantization.h"

#include <cstdint>

#include "check_support.h"

namespace kestrel::ops {

kernels::Requantization MakeRequantization(const fb::Requantization& r, const fb::Tensor& output,
                                           fb::Activation activation) {
  kernels::Requantization q;
  q.multiplier = r.multiplier()->data();
  q.shift = r.shift()->data();
  q.count = static_cast<int32_t>(r.multiplier()->size());
  if (output.type() == fb::ElementType::INT32) {
    q.output_zero_point = 0;
    q.output_min = INT32_MIN;
    q.output_max = INT32_MAX;
  } else {
    q.output_zero_point = check::ZeroPoint(output);
    q.output_min = activation == fb::Activation::RELU ? q.output_zero_point : -128;
    q.output_max = 127;
  }
  return q;
}

}  // namespace kestrel::ops
