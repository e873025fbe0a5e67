// The optimised LSTM cell, written once for every ISA: the gate products through the conv
// driver's matrix-vector path (conv_driver.h), then the element-wise update (lstm_update.h).
// Included only by the per-ISA kernel tables (kernel_table.h); internal linkage for the reason
// given in conv_driver.h.
#ifndef KESTREL_KERNELS_OPTIMIZED_LSTM_DRIVER_H_
#define KESTREL_KERNELS_OPTIMIZED_LSTM_DRIVER_H_

#include <cstdint>
#include <cstring>

#include "kernels/optimized/conv_driver.h"
#include "kernels/optimized/lstm_update.h"
#include "kestrel/kernels/kernel_types.h"
#include "kestrel/kernels/packed_layout.h"
#include "kestrel/kernels/reference.h"

namespace kestrel::kernels::optimized {
namespace {  // internal linkage: every ISA translation unit keeps its own copy (see conv_driver.h)

// Bytes per gate row (4 U) of the cell's own scratch (Workspace::shared): the two int32 products
// and the int16 pre-activation.
constexpr size_t kLstmGateRowBytes = 2 * sizeof(int32_t) + sizeof(int16_t);

// One LSTM step (docs/integer-arithmetic.md, "LSTM cell"): the two gate matrix-vector products
// through the packed-weight path, each requantized per row to Q3.12 (MBQM without a clamp: an
// int32 output of the whole range), summed and saturated to int16; then the element-wise update
// of every unit (lstm_update.h).
template <class Isa>
void LstmCell(const LstmCellParams& params, const int8_t* x, const LstmWeights& weights, int8_t* h_state,
              int16_t* c_state, int8_t* h_out) {
  const int32_t rows = 4 * params.units;
  PackedLayout input_layout, recurrent_layout;
  if (weights.packed_input_weights == nullptr || weights.packed_recurrent_weights == nullptr ||
      !PackedLayoutOf(WeightShape{rows, 1, 1, params.input_size}, &input_layout) ||
      !PackedLayoutOf(WeightShape{rows, 1, 1, params.units}, &recurrent_layout)) {
    reference::LstmCell(params, x, weights, h_state, c_state, h_out);
    return;
  }
  Requantization requant;
  requant.count = rows;
  requant.output_zero_point = 0;
  requant.output_min = INT32_MIN;
  requant.output_max = INT32_MAX;
  int32_t* const from_input = reinterpret_cast<int32_t*>(params.workspace.shared);
  int32_t* const from_recurrent = from_input + rows;
  int16_t* const pre = reinterpret_cast<int16_t*>(from_recurrent + rows);
  requant.multiplier = params.input_multiplier;
  requant.shift = params.input_shift;
  MatrixVector<Isa>(x, params.input_size, params.input_zero_point, weights.packed_input_weights, input_layout,
                    weights.bias, rows, requant, from_input, params.workspace);
  requant.multiplier = params.recurrent_multiplier;
  requant.shift = params.recurrent_shift;
  MatrixVector<Isa>(h_state, params.units, params.hidden_zero_point, weights.packed_recurrent_weights, recurrent_layout,
                    static_cast<const int32_t*>(nullptr), rows, requant, from_recurrent, params.workspace);
  for (int32_t r = 0; r < rows; ++r) {
    const int64_t sum = int64_t{from_input[r]} + from_recurrent[r];
    pre[r] = static_cast<int16_t>(sum < INT16_MIN ? INT16_MIN : (sum > INT16_MAX ? INT16_MAX : sum));
  }
  LstmUpdateUnits<Isa>(params, pre, c_state, h_out);
  std::memcpy(h_state, h_out, static_cast<size_t>(params.units));
}

}  // namespace
}  // namespace kestrel::kernels::optimized

#endif  // KESTREL_KERNELS_OPTIMIZED_LSTM_DRIVER_H_
