// Conv2D: an int8 NHWC convolution with an OHWI int8 filter, an int32 bias, per-channel or
// per-tensor requantization and a fused ReLU (docs/model-format.md, "Operators").
#include <cinttypes>
#include <cstdio>

#include "kestrel/kernels/kernel_types.h"
#include "kestrel/output_shapes.h"
#include "kestrel/packed_weights.h"
#include "ops/operator.h"
#include "ops/operator_text.h"
#include "ops/requantization.h"

namespace kestrel::ops {
namespace {

using Operand = OperatorChecker::Operand;

Status Check(OperatorChecker& c, const OpRef& op) {
  const fb::Conv2DOptions& o = *op.op->options_as_Conv2DOptions();
  const int32_t in = op.input(0), filter = op.input(1), bias = op.input(2), out = op.output();
  KESTREL_RETURN_IF_ERROR(c.ExpectActivationInput(op, "input", in));
  KESTREL_RETURN_IF_ERROR(c.ExpectImage(op, "input", in));
  KESTREL_RETURN_IF_ERROR(c.ExpectWeights(op, "filter", filter));
  const Dims x = DimsOf(c.T(in));
  const Dims f = DimsOf(c.T(filter));
  if (f.rank != 4 || f.d[3] != x.d[3]) {
    return c.OpError(op, "%s has shape %s, expected OHWI with I = %lld input channels",
                     Operand(c, "filter", filter).text, ShapeText(f).text, static_cast<long long>(x.d[3]));
  }
  const int64_t out_channels = f.d[0];
  const double input_scale = Scale(c.T(in));
  KESTREL_RETURN_IF_ERROR(c.ExpectBias(op, "bias", bias, out_channels, input_scale, filter));
  KESTREL_RETURN_IF_ERROR(c.ExpectOutput(op, out));
  KESTREL_RETURN_IF_ERROR(c.ExpectImage(op, "output", out));
  KESTREL_RETURN_IF_ERROR(c.CheckWindowGeometry(op, "kernel", static_cast<int32_t>(f.d[1]),
                                                static_cast<int32_t>(f.d[2]), o.stride_h(), o.stride_w(), o.pad_top(),
                                                o.pad_bottom(), o.pad_left(), o.pad_right()));
  Dims expected;
  expected.rank = 4;
  expected.d[0] = 1;
  expected.d[1] = ConvOutputSize(x.d[1], f.d[1], o.stride_h(), o.pad_top(), o.pad_bottom());
  expected.d[2] = ConvOutputSize(x.d[2], f.d[2], o.stride_w(), o.pad_left(), o.pad_right());
  expected.d[3] = out_channels;
  if (expected.d[1] < 1 || expected.d[2] < 1) {
    return c.OpError(op, "the %lldx%lld kernel does not fit the padded %lldx%lld input", static_cast<long long>(f.d[1]),
                     static_cast<long long>(f.d[2]), static_cast<long long>(x.d[1]), static_cast<long long>(x.d[2]));
  }
  KESTREL_RETURN_IF_ERROR(c.ExpectShape(op, "output", out, expected));
  KESTREL_RETURN_IF_ERROR(c.CheckActivation(op, o.activation(), out));
  KESTREL_RETURN_IF_ERROR(c.CheckRequant(op, "requant", o.requant(), out_channels, true, input_scale / Scale(c.T(out)),
                                         c.T(filter).quantization()->scale()));
  return c.CheckAccumulator(op, "filter", f.d[1] * f.d[2] * f.d[3], bias);
}

ScratchRequest Scratch(const Model&, const fb::Operator&, const kernels::KernelScratch&) { return {true, 0}; }

void Run(const Interpreter& interpreter, const fb::Operator& op, const kernels::Workspace& workspace) {
  const fb::Conv2DOptions& o = *op.options_as_Conv2DOptions();
  const int32_t input = op.inputs()->Get(0), filter = op.inputs()->Get(1), bias = op.inputs()->Get(2);
  const int32_t output = op.outputs()->Get(0);
  const auto& filter_shape = *interpreter.model().tensor(filter).shape();
  kernels::Conv2DParams params;
  params.stride_h = o.stride_h();
  params.stride_w = o.stride_w();
  params.pad_top = o.pad_top();
  params.pad_left = o.pad_left();
  params.input_zero_point = ZeroPoint(interpreter.model().tensor(input));
  params.requant = MakeRequantization(*o.requant(), interpreter.model().tensor(output), o.activation());
  params.workspace = workspace;
  kernels::ConvFilter weights;
  weights.data = reinterpret_cast<const int8_t*>(interpreter.tensor_data(filter));
  weights.bias = reinterpret_cast<const int32_t*>(interpreter.tensor_data(bias));
  weights.out_channels = filter_shape.Get(0);
  weights.kernel_h = filter_shape.Get(1);
  weights.kernel_w = filter_shape.Get(2);
  weights.in_channels = filter_shape.Get(3);
  weights.packed = PackedWeights(interpreter.model().fb(), filter);
  interpreter.kernels().conv2d(params, interpreter.InputView(input), weights, interpreter.OutputView(output));
}

// Every output element is a dot product over kernel_h * kernel_w * in_channels (the filter's
// row; taps in the padding are counted too, as the usual GoogLeNet figure does).
int64_t Macs(const Model& model, const fb::Operator& op) {
  const auto& filter = *model.tensor(op.inputs()->Get(1)).shape();
  return ElementCount(model.tensor(op.outputs()->Get(0))) * int64_t{filter.Get(1)} * filter.Get(2) * filter.Get(3);
}

// "3x3/2 pad 1 relu"
void Describe(const Model& model, const fb::Operator& op, char* text, size_t size) {
  const fb::Conv2DOptions& o = *op.options_as_Conv2DOptions();
  const auto& f = *model.tensor(op.inputs()->Get(1)).shape();
  char pads[48];
  PadText(o.pad_top(), o.pad_bottom(), o.pad_left(), o.pad_right(), pads, sizeof pads);
  std::snprintf(text, size, "%" PRId32 "x%" PRId32 "/%" PRId32 "%s%s", f.Get(1), f.Get(2), o.stride_h(), pads,
                o.activation() == fb::Activation::RELU ? " relu" : "");
}

bool HasKernels(const kernels::KernelTable& table) { return table.conv2d != nullptr; }

}  // namespace

const OperatorDef kConv2D = {"Conv2D",  StageBit(Stage::kBackbone), 3, true, Check, Scratch, Run, Macs, Describe,
                             HasKernels};

}  // namespace kestrel::ops
