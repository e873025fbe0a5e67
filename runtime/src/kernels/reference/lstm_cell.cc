// Reference LSTM cell step, TFLite's "8x8_16" integer scheme (docs/integer-arithmetic.md,
// "LSTM cell"): int8 input, weights and hidden state, int16 gates and cell state.
#include <cstddef>
#include <cstdint>

#include "gemmlowp/fixedpoint/fixedpoint.h"
#include "kestrel/kernels/reference.h"
#include "kestrel/kernels/requantize.h"

namespace kestrel::kernels::reference {
namespace {

using GateInput = gemmlowp::FixedPoint<int16_t, 3>;     // Q3.12: pre-activations in [-8, 8)
using UnitInterval = gemmlowp::FixedPoint<int16_t, 0>;  // Q0.15: activations in [-1, 1)

constexpr int kGateFractionBits = 15;  // i, f, g, o are Q0.15

int16_t SaturateToInt16(int64_t x) {
  return static_cast<int16_t>(x < INT16_MIN ? INT16_MIN : (x > INT16_MAX ? INT16_MAX : x));
}

// sum_k (a[k] - zero_point) * w[k]
int32_t DotProduct(const int8_t* a, int32_t zero_point, const int8_t* w, int32_t n) {
  int32_t acc = 0;
  for (int32_t k = 0; k < n; ++k) acc += (int32_t{a[k]} - zero_point) * w[k];
  return acc;
}

// Gate row r's pre-activation in Q3.12: the input and recurrent parts are requantized
// separately (their scales differ), added in int64 and saturated to int16.
int16_t GatePreActivation(const LstmCellParams& params, const int8_t* x, const int8_t* h, const LstmWeights& weights,
                          int32_t r) {
  const int32_t input_acc =
      weights.bias[r] + DotProduct(x, params.input_zero_point, weights.input_weights + ptrdiff_t{r} * params.input_size,
                                   params.input_size);
  const int32_t recurrent_acc =
      DotProduct(h, params.hidden_zero_point, weights.recurrent_weights + ptrdiff_t{r} * params.units, params.units);
  const int32_t from_input =
      MultiplyByQuantizedMultiplier(input_acc, params.input_multiplier[r], params.input_shift[r]);
  const int32_t from_recurrent =
      MultiplyByQuantizedMultiplier(recurrent_acc, params.recurrent_multiplier[r], params.recurrent_shift[r]);
  return SaturateToInt16(int64_t{from_input} + from_recurrent);
}

int16_t Logistic(int16_t pre) { return gemmlowp::logistic(GateInput::FromRaw(pre)).raw(); }
int16_t Tanh(int16_t pre) { return gemmlowp::tanh(GateInput::FromRaw(pre)).raw(); }

// The new state of one unit from its four gate pre-activations (Q3.12), for cell state
// Q(kCellIntegerBits).(15 - kCellIntegerBits); the integer steps are LstmNewCellState and
// LstmHiddenValue (below).
template <int kCellIntegerBits>
void UpdateUnit(const LstmCellParams& params, int16_t pre_input, int16_t pre_forget, int16_t pre_candidate,
                int16_t pre_output, int16_t* c, int8_t* h) {
  using CellState = gemmlowp::FixedPoint<int16_t, kCellIntegerBits>;
  const int16_t cell =
      LstmNewCellState(kCellIntegerBits, Logistic(pre_input), Logistic(pre_forget), Tanh(pre_candidate), *c);
  *c = cell;
  *h = LstmHiddenValue(params, Logistic(pre_output), gemmlowp::tanh(CellState::FromRaw(cell)).raw());
}

// One step: unit u's gate rows are u (input), U + u (forget), 2U + u (cell candidate) and
// 3U + u (output). All gates read the old h_state; the new h goes to h_out first and to h_state
// at the end.
template <int kCellIntegerBits>
void LstmCellStep(const LstmCellParams& params, const int8_t* x, const LstmWeights& weights, int8_t* h_state,
                  int16_t* c_state, int8_t* h_out) {
  const int32_t units = params.units;
  for (int32_t u = 0; u < units; ++u) {
    UpdateUnit<kCellIntegerBits>(params, GatePreActivation(params, x, h_state, weights, u),
                                 GatePreActivation(params, x, h_state, weights, units + u),
                                 GatePreActivation(params, x, h_state, weights, 2 * units + u),
                                 GatePreActivation(params, x, h_state, weights, 3 * units + u), &c_state[u], &h_out[u]);
  }
  for (int32_t u = 0; u < units; ++u) h_state[u] = h_out[u];
}

}  // namespace

//   c' = saturate_int16(RDBPOT(f * c, 15) + RDBPOT(i * g, 15 + cell_integer_bits))
//     (f * c has scale 2^-15 * s_c, i * g has 2^-30; both end at s_c = 2^(cell_integer_bits - 15))
int16_t LstmNewCellState(int32_t cell_integer_bits, int16_t input_gate, int16_t forget_gate, int16_t candidate,
                         int16_t cell_state) {
  const int32_t kept = gemmlowp::RoundingDivideByPOT(int32_t{forget_gate} * cell_state, kGateFractionBits);
  const int32_t added =
      gemmlowp::RoundingDivideByPOT(int32_t{input_gate} * candidate, kGateFractionBits + cell_integer_bits);
  return SaturateToInt16(int64_t{kept} + added);
}

//   h' = clamp(MBQM(o * tanh(c'), hidden_multiplier, hidden_shift) + hidden_zero_point, -128, 127)
//     (o * tanh(c') has scale 2^-30; hidden_requant maps it to s_h)
int8_t LstmHiddenValue(const LstmCellParams& params, int16_t output_gate, int16_t cell_tanh) {
  return static_cast<int8_t>(AddZeroPointAndClamp(
      MultiplyByQuantizedMultiplier(int32_t{output_gate} * cell_tanh, params.hidden_multiplier, params.hidden_shift),
      params.hidden_zero_point, INT8_MIN, INT8_MAX));
}

void LstmCell(const LstmCellParams& params, const int8_t* x, const LstmWeights& weights, int8_t* h_state,
              int16_t* c_state, int8_t* h_out) {
  WithCellIntegerBits(params.cell_integer_bits, [&](auto bits) {
    LstmCellStep<decltype(bits)::value>(params, x, weights, h_state, c_state, h_out);
  });
}

void LstmUpdateUnits(const LstmCellParams& params, const int16_t* pre, int16_t* c_state, int8_t* h_out) {
  const int32_t units = params.units;
  WithCellIntegerBits(params.cell_integer_bits, [&](auto bits) {
    for (int32_t u = 0; u < units; ++u) {
      UpdateUnit<decltype(bits)::value>(params, pre[u], pre[units + u], pre[2 * units + u], pre[3 * units + u],
                                        &c_state[u], &h_out[u]);
    }
  });
}

}  // namespace kestrel::kernels::reference
