// FullyConnected: an int8 vector times an [outputs, inputs] int8 matrix plus an int32 bias,
// requantized to int8 (with a fused ReLU) or kept as int32 for the pose output.
#include <cinttypes>
#include <cstdio>

#include "kestrel/kernels/kernel_types.h"
#include "kestrel/output_shapes.h"
#include "kestrel/packed_weights.h"
#include "ops/operator.h"
#include "ops/requantization.h"

namespace kestrel::ops {
namespace {

using Operand = OperatorChecker::Operand;

Status Check(OperatorChecker& c, const OpRef& op) {
  const fb::FullyConnectedOptions& o = *op.op->options_as_FullyConnectedOptions();
  const int32_t in = op.input(0), weights = op.input(1), bias = op.input(2), out = op.output();
  KESTREL_RETURN_IF_ERROR(c.ExpectActivationInput(op, "input", in));
  KESTREL_RETURN_IF_ERROR(c.ExpectType(op, "input", in, fb::ElementType::INT8));
  KESTREL_RETURN_IF_ERROR(c.ExpectPerTensorQuantization(op, "input", in));
  KESTREL_RETURN_IF_ERROR(c.ExpectWeights(op, "weights", weights));
  const int64_t input_size = ElementCount(c.T(in));
  const Dims w = DimsOf(c.T(weights));
  if (w.rank != 2 || w.d[1] != input_size) {
    return c.OpError(op, "%s has shape %s, expected [outputs, %lld] for the input's %lld elements",
                     Operand(c, "weights", weights).text, ShapeText(w).text, static_cast<long long>(input_size),
                     static_cast<long long>(input_size));
  }
  const int64_t outputs = w.d[0];
  const double input_scale = Scale(c.T(in));
  KESTREL_RETURN_IF_ERROR(c.ExpectBias(op, "bias", bias, outputs, input_scale, weights));
  KESTREL_RETURN_IF_ERROR(c.ExpectOutput(op, out));
  const fb::ElementType out_type = c.T(out).type();
  if (out_type != fb::ElementType::INT8 && out_type != fb::ElementType::INT32) {
    return c.OpError(op, "%s is %s, expected int8 or int32", Operand(c, "output", out).text, TypeName(out_type));
  }
  KESTREL_RETURN_IF_ERROR(c.ExpectPerTensorQuantization(op, "output", out));
  Dims expected;
  expected.rank = 2;
  expected.d[0] = 1;
  expected.d[1] = outputs;
  KESTREL_RETURN_IF_ERROR(c.ExpectShape(op, "output", out, expected));
  KESTREL_RETURN_IF_ERROR(c.CheckActivation(op, o.activation(), out));
  KESTREL_RETURN_IF_ERROR(c.CheckRequant(op, "requant", o.requant(), outputs, true, input_scale / Scale(c.T(out)),
                                         c.T(weights).quantization()->scale()));
  return c.CheckAccumulator(op, "weights", input_size, bias);
}

ScratchRequest Scratch(const Model&, const fb::Operator&, const kernels::KernelScratch&) { return {true, 0}; }

void Run(const Interpreter& interpreter, const fb::Operator& op, const kernels::Workspace& workspace) {
  const fb::FullyConnectedOptions& o = *op.options_as_FullyConnectedOptions();
  const int32_t input = op.inputs()->Get(0), weights = op.inputs()->Get(1), bias = op.inputs()->Get(2);
  const int32_t output = op.outputs()->Get(0);
  const fb::Tensor& out = interpreter.model().tensor(output);
  kernels::FullyConnectedParams params;
  params.input_size = interpreter.model().tensor(weights).shape()->Get(1);
  params.output_size = interpreter.model().tensor(weights).shape()->Get(0);
  params.input_zero_point = ZeroPoint(interpreter.model().tensor(input));
  params.requant = MakeRequantization(*o.requant(), out, o.activation());
  params.packed_weights = PackedWeights(interpreter.model().fb(), weights);
  params.workspace = workspace;
  const auto* x = reinterpret_cast<const int8_t*>(interpreter.tensor_data(input));
  const auto* w = reinterpret_cast<const int8_t*>(interpreter.tensor_data(weights));
  const auto* b = reinterpret_cast<const int32_t*>(interpreter.tensor_data(bias));
  if (out.type() == fb::ElementType::INT32) {
    interpreter.kernels().fully_connected_int32(params, x, w, b,
                                                reinterpret_cast<int32_t*>(interpreter.plan().tensor_data(output)));
  } else {
    interpreter.kernels().fully_connected_int8(params, x, w, b,
                                               reinterpret_cast<int8_t*>(interpreter.plan().tensor_data(output)));
  }
}

int64_t Macs(const Model& model, const fb::Operator& op) { return ElementCount(model.tensor(op.inputs()->Get(1))); }

// "relu" or nothing
void Describe(const Model&, const fb::Operator& op, char* text, size_t size) {
  std::snprintf(text, size, "%s",
                op.options_as_FullyConnectedOptions()->activation() == fb::Activation::RELU ? "relu" : "");
}

bool HasKernels(const kernels::KernelTable& table) {
  return table.fully_connected_int8 != nullptr && table.fully_connected_int32 != nullptr;
}

}  // namespace

const OperatorDef kFullyConnected = {"FullyConnected",
                                     StageBit(Stage::kBackbone) | StageBit(Stage::kReadout),
                                     3,
                                     false,
                                     Check,
                                     Scratch,
                                     Run,
                                     Macs,
                                     Describe,
                                     HasKernels};

}  // namespace kestrel::ops
