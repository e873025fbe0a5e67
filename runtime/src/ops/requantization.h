// The kernels' requantization of an operator's output, from the file's multipliers and shifts.
// Internal to the runtime.
#ifndef KESTREL_SRC_OPS_REQUANTIZATION_H_
#define KESTREL_SRC_OPS_REQUANTIZATION_H_

#include "kestrel/kernels/kernel_types.h"
#include "kestrel/schema/kestrel_model_generated.h"

namespace kestrel::ops {

// int8 outputs clamp to [-128, 127] (ReLU: from the zero point up), int32 ones to the whole
// int32 range.
kernels::Requantization MakeRequantization(const fb::Requantization& r, const fb::Tensor& output,
                                           fb::Activation activation);

}  // namespace kestrel::ops

#endif  // KESTREL_SRC_OPS_REQUANTIZATION_H_
