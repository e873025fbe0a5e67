// LstmCell: one step of an LSTM cell in integer arithmetic (gates in Q3.12, the cell state int16
// with cell_integer_bits integer bits), updating its own state tensors in place
// (docs/integer-arithmetic.md, "LSTM").
#include <cinttypes>
#include <cmath>
#include <cstdio>

#include "kestrel/kernels/kernel_types.h"
#include "kestrel/kernels/reference.h"
#include "kestrel/output_shapes.h"
#include "kestrel/packed_weights.h"
#include "ops/operator.h"

namespace kestrel::ops {
namespace {

using Operand = OperatorChecker::Operand;

Status Check(OperatorChecker& c, const OpRef& op) {
  const fb::LstmCellOptions& o = *op.op->options_as_LstmCellOptions();
  const int32_t x = op.input(0), wx = op.input(1), wh = op.input(2), bias = op.input(3);
  const int32_t h_state = op.input(4), c_state = op.input(5), out = op.output();
  KESTREL_RETURN_IF_ERROR(c.ExpectActivationInput(op, "x", x));
  KESTREL_RETURN_IF_ERROR(c.ExpectType(op, "x", x, fb::ElementType::INT8));
  KESTREL_RETURN_IF_ERROR(c.ExpectPerTensorQuantization(op, "x", x));
  const int64_t input_size = ElementCount(c.T(x));

  if (h_state == c_state) return c.OpError(op, "h_state and c_state are the same tensor");
  for (const int32_t state : {h_state, c_state}) {
    const char* role = state == h_state ? "h_state" : "c_state";
    if (!c.T(state).is_state()) return c.OpError(op, "%s is not marked is_state", Operand(c, role, state).text);
    KESTREL_RETURN_IF_ERROR(c.ClaimState(op, role, state));
    KESTREL_RETURN_IF_ERROR(c.ExpectPerTensorQuantization(op, role, state));
  }
  KESTREL_RETURN_IF_ERROR(c.ExpectType(op, "h_state", h_state, fb::ElementType::INT8));
  KESTREL_RETURN_IF_ERROR(c.ExpectType(op, "c_state", c_state, fb::ElementType::INT16));
  const Dims h = DimsOf(c.T(h_state));
  if (h.rank != 2 || h.d[0] != 1) {
    return c.OpError(op, "%s has shape %s, expected [1, units]", Operand(c, "h_state", h_state).text,
                     ShapeText(h).text);
  }
  const int64_t units = h.d[1];
  Dims state_shape = h;
  KESTREL_RETURN_IF_ERROR(c.ExpectShape(op, "c_state", c_state, state_shape));

  if (o.cell_integer_bits() < kernels::kMinCellIntegerBits || o.cell_integer_bits() > kernels::kMaxCellIntegerBits) {
    return c.OpError(op, "cell_integer_bits = %" PRId32 " outside %" PRId32 "..%" PRId32, o.cell_integer_bits(),
                     kernels::kMinCellIntegerBits, kernels::kMaxCellIntegerBits);
  }
  const double cell_scale = std::ldexp(1.0, -(15 - o.cell_integer_bits()));
  if (Scale(c.T(c_state)) != cell_scale) {
    return c.OpError(op, "%s has scale %g, cell_integer_bits %" PRId32 " needs 2^-%" PRId32,
                     Operand(c, "c_state", c_state).text, static_cast<double>(Scale(c.T(c_state))),
                     o.cell_integer_bits(), 15 - o.cell_integer_bits());
  }

  KESTREL_RETURN_IF_ERROR(c.ExpectWeights(op, "input_weights", wx));
  KESTREL_RETURN_IF_ERROR(c.ExpectWeights(op, "recurrent_weights", wh));
  Dims expected;
  expected.rank = 2;
  expected.d[0] = 4 * units;
  expected.d[1] = input_size;
  KESTREL_RETURN_IF_ERROR(c.ExpectShape(op, "input_weights", wx, expected));
  expected.d[1] = units;
  KESTREL_RETURN_IF_ERROR(c.ExpectShape(op, "recurrent_weights", wh, expected));
  const double x_scale = Scale(c.T(x));
  const double h_scale = Scale(c.T(h_state));
  KESTREL_RETURN_IF_ERROR(c.ExpectBias(op, "bias", bias, 4 * units, x_scale, wx));

  KESTREL_RETURN_IF_ERROR(c.ExpectOutput(op, out));
  KESTREL_RETURN_IF_ERROR(c.ExpectType(op, "output", out, fb::ElementType::INT8));
  KESTREL_RETURN_IF_ERROR(c.ExpectShape(op, "output", out, state_shape));
  KESTREL_RETURN_IF_ERROR(c.ExpectPerTensorQuantization(op, "output", out));
  KESTREL_RETURN_IF_ERROR(c.ExpectSameQuantization(op, "output", out, h_state, "h keeps h_state's quantization"));

  // Gate pre-activations are Q3.12 (scale 2^-12); o * tanh(c) is Q0.30.
  const double gate_scale = std::ldexp(1.0, -12);
  KESTREL_RETURN_IF_ERROR(c.CheckRequant(op, "input_requant", o.input_requant(), 4 * units, false, x_scale / gate_scale,
                                         c.T(wx).quantization()->scale()));
  KESTREL_RETURN_IF_ERROR(c.CheckRequant(op, "recurrent_requant", o.recurrent_requant(), 4 * units, false,
                                         h_scale / gate_scale, c.T(wh).quantization()->scale()));
  KESTREL_RETURN_IF_ERROR(
      c.CheckRequant(op, "hidden_requant", o.hidden_requant(), 1, false, std::ldexp(1.0, -30) / h_scale, nullptr));
  KESTREL_RETURN_IF_ERROR(c.CheckAccumulator(op, "input_weights", input_size, bias));
  return c.CheckAccumulator(op, "recurrent_weights", units, -1);
}

// The gate products run as tasks; the cell keeps its 4U gate rows in the shared part.
ScratchRequest Scratch(const Model& model, const fb::Operator& op, const kernels::KernelScratch& scratch) {
  const int64_t units = model.tensor(op.inputs()->Get(4)).shape()->Get(1);
  return {true, static_cast<uint64_t>(4 * units) * scratch.lstm_gate_row_bytes};
}

void Run(const Interpreter& interpreter, const fb::Operator& op, const kernels::Workspace& workspace) {
  const fb::LstmCellOptions& o = *op.options_as_LstmCellOptions();
  const auto& in = *op.inputs();
  const int32_t x = in.Get(0), h_state = in.Get(4), c_state = in.Get(5);
  const int32_t output = op.outputs()->Get(0);
  kernels::LstmCellParams params;
  params.input_size = interpreter.model().tensor(in.Get(1)).shape()->Get(1);
  params.units = interpreter.model().tensor(h_state).shape()->Get(1);
  params.input_zero_point = ZeroPoint(interpreter.model().tensor(x));
  params.hidden_zero_point = ZeroPoint(interpreter.model().tensor(h_state));
  params.input_multiplier = o.input_requant()->multiplier()->data();
  params.input_shift = o.input_requant()->shift()->data();
  params.recurrent_multiplier = o.recurrent_requant()->multiplier()->data();
  params.recurrent_shift = o.recurrent_requant()->shift()->data();
  params.hidden_multiplier = o.hidden_requant()->multiplier()->Get(0);
  params.hidden_shift = o.hidden_requant()->shift()->Get(0);
  params.cell_integer_bits = o.cell_integer_bits();
  params.workspace = workspace;
  kernels::LstmWeights weights;
  weights.input_weights = reinterpret_cast<const int8_t*>(interpreter.tensor_data(in.Get(1)));
  weights.recurrent_weights = reinterpret_cast<const int8_t*>(interpreter.tensor_data(in.Get(2)));
  weights.bias = reinterpret_cast<const int32_t*>(interpreter.tensor_data(in.Get(3)));
  weights.packed_input_weights = PackedWeights(interpreter.model().fb(), in.Get(1));
  weights.packed_recurrent_weights = PackedWeights(interpreter.model().fb(), in.Get(2));
  interpreter.kernels().lstm_cell(params, reinterpret_cast<const int8_t*>(interpreter.tensor_data(x)), weights,
                                  reinterpret_cast<int8_t*>(interpreter.plan().tensor_data(h_state)),
                                  reinterpret_cast<int16_t*>(interpreter.plan().tensor_data(c_state)),
                                  reinterpret_cast<int8_t*>(interpreter.plan().tensor_data(output)));
}

// The input and recurrent matrices' dot products.
int64_t Macs(const Model& model, const fb::Operator& op) {
  return ElementCount(model.tensor(op.inputs()->Get(1))) + ElementCount(model.tensor(op.inputs()->Get(2)));
}

// "cell_integer_bits 3"
void Describe(const Model&, const fb::Operator& op, char* text, size_t size) {
  std::snprintf(text, size, "cell_integer_bits %" PRId32, op.options_as_LstmCellOptions()->cell_integer_bits());
}

bool HasKernels(const kernels::KernelTable& table) {
  return table.lstm_cell != nullptr && table.lstm_update_units != nullptr;
}

}  // namespace

const OperatorDef kLstmCell = {"LstmCell", StageBit(Stage::kRecurrent), 6, false, Check, Scratch, Run, Macs, Describe,
                               HasKernels};

}  // namespace kestrel::ops
