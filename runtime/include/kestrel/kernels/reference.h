// Reference kernels: plain loops that follow docs/integer-arithmetic.md literally. They define
// the runtime's results; every optimised KernelTable must reproduce their bits.
//
// Preconditions (the model verifier checks them; under them no kernel has undefined behaviour):
//  - Views: data covers element (y * width + x) * pixel_stride + c for every y < height,
//    x < width, c < channels; pixel_stride >= channels; sizes >= 1. An output never overlaps an
//    input, weight, bias or requantization array (copy_channels: see below).
//  - Requantization: every shift in [kMinRequantShift, kMaxRequantShift] (requantize.h); count
//    is 1 or the number of output channels; output_min <= output_max inside the output type's
//    range. (The multiplier is in [2^30, 2^31) by the format's rules; any int32 is defined.)
//  - Zero points of int8 inputs lie in [-128, 127], so |q - zero_point| <= 255.
//  - Accumulators fit int32: for a dot product of K terms (conv K = kernel_h * kernel_w *
//    in_channels, fully connected K = input_size, LSTM K = input_size and, separately, K = units
//    for the recurrent part) K * 255 * 128 + max|bias| < 2^31.
//  - Conv 2D: filter.in_channels == input.channels, filter.out_channels == output.channels,
//    kernel sizes >= 1. Strides and pads may be any int32: positions are computed in int64 and
//    taps outside the input are skipped.
//  - Pools: input.channels == output.channels, filter sizes >= 1, filter_h * filter_w <= 2^23
//    (the int32 window sum and its rounding cannot overflow), and every window holds at least
//    one input element: pad_top < filter_h, pad_left < filter_w,
//    (output.height - 1) * stride_h - pad_top < input.height, and likewise for the width.
//  - copy_channels: equal height, width and channels; input and output either are the same
//    memory (same data pointer and pixel_stride: nothing to do) or do not overlap.
//  - LSTM cell: cell_integer_bits in [kMinCellIntegerBits, kMaxCellIntegerBits]; h_out
//    overlaps none of x, h_state, c_state.
#ifndef KESTREL_KERNELS_REFERENCE_H_
#define KESTREL_KERNELS_REFERENCE_H_

#include <cstdint>
#include <type_traits>

#include "kestrel/kernels/kernel_types.h"

namespace kestrel::kernels {

// The version of docs/integer-arithmetic.md these kernels implement. Any change that alters one
// bit of one kernel output, for some input, raises it.
constexpr int32_t kIntegerArithmeticVersion = 1;

// The LSTM cell's tanh(c) is gemmlowp's tanh on FixedPoint<int16_t, cell_integer_bits>, a
// template: the kernel instantiates these values (cell state range +-2^cell_integer_bits).
constexpr int32_t kMinCellIntegerBits = 0;
constexpr int32_t kMaxCellIntegerBits = 6;

// Calls step(std::integral_constant<int, B>()) for B = cell_integer_bits (the templates above need
// it at compile time); nothing for a value outside the range, which the verifier rejects.
template <typename Step>
void WithCellIntegerBits(int32_t cell_integer_bits, Step&& step) {
  static_assert(kMinCellIntegerBits == 0 && kMaxCellIntegerBits == 6, "the cases below instantiate 0..6");
  switch (cell_integer_bits) {
    case 0:
      return step(std::integral_constant<int, 0>());
    case 1:
      return step(std::integral_constant<int, 1>());
    case 2:
      return step(std::integral_constant<int, 2>());
    case 3:
      return step(std::integral_constant<int, 3>());
    case 4:
      return step(std::integral_constant<int, 4>());
    case 5:
      return step(std::integral_constant<int, 5>());
    case 6:
      return step(std::integral_constant<int, 6>());
  }
}

// Pose output layout: x, y, z in metres as Q15.16, then w, x, y, z as Q1.30.
constexpr int32_t kPoseOutputSize = 7;
constexpr int32_t kPositionFractionBits = 16;
constexpr int32_t kQuaternionFractionBits = 30;

const KernelTable& ReferenceKernels();

namespace reference {

void Conv2D(const Conv2DParams& params, const ConstInt8View& input, const ConvFilter& filter, const Int8View& output);
void MaxPool2D(const Pool2DParams& params, const ConstInt8View& input, const Int8View& output);
void AveragePool2D(const Pool2DParams& params, const ConstInt8View& input, const Int8View& output);
void CopyChannels(const ConstInt8View& input, const Int8View& output);
void FullyConnectedInt8(const FullyConnectedParams& params, const int8_t* input, const int8_t* weights,
                        const int32_t* bias, int8_t* output);
void FullyConnectedInt32(const FullyConnectedParams& params, const int8_t* input, const int8_t* weights,
                         const int32_t* bias, int32_t* output);
void LstmCell(const LstmCellParams& params, const int8_t* x, const LstmWeights& weights, int8_t* h_state,
              int16_t* c_state, int8_t* h_out);
// The second half of LstmCell, for kernels that compute the gate pre-activations themselves:
// from pre[4U] (Q3.12, gate rows as in LstmCellParams) the new cell state (into c_state) and
// hidden values (into h_out) of every unit; h_state is not touched.
void LstmUpdateUnits(const LstmCellParams& params, const int16_t* pre, int16_t* c_state, int8_t* h_out);
// The integer steps of one unit's update around its activations, for kernels that compute the
// activations (gemmlowp's logistic and tanh) several units at a time: the new cell state from the
// unit's gates i, f, g (Q0.15) and its cell state, and the hidden value from its output gate o
// (Q0.15) and the tanh of its new cell state (Q0.15). LstmUpdateUnits is these two around the
// activations.
int16_t LstmNewCellState(int32_t cell_integer_bits, int16_t input_gate, int16_t forget_gate, int16_t candidate,
                         int16_t cell_state);
int8_t LstmHiddenValue(const LstmCellParams& params, int16_t output_gate, int16_t cell_tanh);
// position: 3 int32, orientation: 4 int32 (w, x, y, z), pose: kPoseOutputSize int32.
void PoseOutput(const PoseOutputParams& params, const int32_t* position, const int32_t* orientation, int32_t* pose);

}  // namespace reference
}  // namespace kestrel::kernels

#endif  // KESTREL_KERNELS_REFERENCE_H_
