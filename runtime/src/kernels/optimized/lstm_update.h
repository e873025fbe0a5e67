// The optimised LSTM cell's element-wise update, written once for every ISA: gemmlowp's
// logistic and tanh (the contract's definition of the activations, docs/integer-arithmetic.md
// "LSTM cell") evaluated on Isa::kInt16Lanes units at a time through gemmlowp's own SIMD
// specialisation of FixedPoint (its raw type is Isa::Int16Lanes), and the reference's integer
// steps of each unit around them (reference::LstmNewCellState, reference::LstmHiddenValue).
// gemmlowp defines every SIMD operation to give the scalar's result in each lane, so the update
// equals reference::LstmUpdateUnits bit for bit (tested over every pre-activation value).
// Included only by the ISA translation units, through kernel_table.h.
#ifndef KESTREL_KERNELS_OPTIMIZED_LSTM_UPDATE_H_
#define KESTREL_KERNELS_OPTIMIZED_LSTM_UPDATE_H_

#include <cstdint>
#include <cstring>

#include "kernels/optimized/gemmlowp_local.h"
#include "kestrel/kernels/kernel_types.h"
#include "kestrel/kernels/reference.h"

namespace kestrel::kernels::optimized {
namespace {  // internal linkage: every ISA translation unit keeps its own copy (see conv_driver.h)

// n <= kInt16Lanes values from `values`, zeros in the other lanes.
template <class Isa>
typename Isa::Int16Lanes LoadUnits(const int16_t* values, int32_t n) {
  int16_t lanes[Isa::kInt16Lanes] = {};
  std::memcpy(lanes, values, sizeof(int16_t) * static_cast<size_t>(n));
  return Isa::LoadInt16Lanes(lanes);
}

template <class Isa, int kCellIntegerBits>
void UpdateUnitsWithCellBits(const LstmCellParams& params, const int16_t* pre, int16_t* c_state, int8_t* h_out) {
  using Lanes = typename Isa::Int16Lanes;
  using GateInput = gemmlowp::FixedPoint<Lanes, 3>;  // Q3.12 pre-activations
  using CellState = gemmlowp::FixedPoint<Lanes, kCellIntegerBits>;
  constexpr int32_t kN = Isa::kInt16Lanes;
  const int32_t units = params.units;
  for (int32_t first = 0; first < units; first += kN) {
    const int32_t n = units - first < kN ? units - first : kN;
    // Gate rows: input u, forget U + u, candidate 2U + u, output 3U + u.
    int16_t input[kN], forget[kN], candidate[kN], output[kN], cell[kN], cell_tanh[kN];
    Isa::StoreInt16Lanes(input, gemmlowp::logistic(GateInput::FromRaw(LoadUnits<Isa>(pre + first, n))).raw());
    Isa::StoreInt16Lanes(forget, gemmlowp::logistic(GateInput::FromRaw(LoadUnits<Isa>(pre + units + first, n))).raw());
    Isa::StoreInt16Lanes(candidate,
                         gemmlowp::tanh(GateInput::FromRaw(LoadUnits<Isa>(pre + 2 * units + first, n))).raw());
    Isa::StoreInt16Lanes(output,
                         gemmlowp::logistic(GateInput::FromRaw(LoadUnits<Isa>(pre + 3 * units + first, n))).raw());
    for (int32_t i = 0; i < n; ++i) {
      cell[i] = reference::LstmNewCellState(kCellIntegerBits, input[i], forget[i], candidate[i], c_state[first + i]);
      c_state[first + i] = cell[i];
    }
    Isa::StoreInt16Lanes(cell_tanh, gemmlowp::tanh(CellState::FromRaw(LoadUnits<Isa>(cell, n))).raw());
    for (int32_t i = 0; i < n; ++i) h_out[first + i] = reference::LstmHiddenValue(params, output[i], cell_tanh[i]);
  }
}

// reference::LstmUpdateUnits, several units at a time.
template <class Isa>
void LstmUpdateUnits(const LstmCellParams& params, const int16_t* pre, int16_t* c_state, int8_t* h_out) {
  WithCellIntegerBits(params.cell_integer_bits, [&](auto bits) {
    UpdateUnitsWithCellBits<Isa, decltype(bits)::value>(params, pre, c_state, h_out);
  });
}

}  // namespace
}  // namespace kestrel::kernels::optimized

#endif  // KESTREL_KERNELS_OPTIMIZED_LSTM_UPDATE_H_
