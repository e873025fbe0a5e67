// Concat: int8 NHWC tensors of one height, width and quantization joined along the channels.
// Inputs the planner placed as channel slices of the output are already in place; the others are
// copied.
#include <cinttypes>
#include <cstdio>

#include "kestrel/kernels/kernel_types.h"
#include "kestrel/output_shapes.h"
#include "ops/operator.h"

namespace kestrel::ops {
namespace {

using Operand = OperatorChecker::Operand;

Status Check(OperatorChecker& c, const OpRef& op) {
  const fb::ConcatOptions& o = *op.op->options_as_ConcatOptions();
  if (o.axis() != 3) return c.OpError(op, "axis = %" PRId32 ": only the channel axis (3) is supported", o.axis());
  const int32_t out = op.output();
  KESTREL_RETURN_IF_ERROR(c.ExpectOutput(op, out));
  KESTREL_RETURN_IF_ERROR(c.ExpectImage(op, "output", out));
  const Dims y = DimsOf(c.T(out));
  int64_t channels = 0;
  for (uint32_t i = 0; i < op.op->inputs()->size(); ++i) {
    const int32_t in = op.input(i);
    KESTREL_RETURN_IF_ERROR(c.ExpectActivationInput(op, "input", in));
    KESTREL_RETURN_IF_ERROR(c.ExpectImage(op, "input", in));
    const Dims x = DimsOf(c.T(in));
    if (x.d[1] != y.d[1] || x.d[2] != y.d[2]) {
      return c.OpError(op, "%s is %s, the output %s: inputs must match its height and width",
                       Operand(c, "input", in).text, ShapeText(x).text, ShapeText(y).text);
    }
    KESTREL_RETURN_IF_ERROR(c.ExpectSameQuantization(op, "input", in, out, "concat inputs share its quantization"));
    channels += x.d[3];
  }
  if (channels != y.d[3]) {
    return c.OpError(op, "the inputs have %lld channels together, the output %lld", static_cast<long long>(channels),
                     static_cast<long long>(y.d[3]));
  }
  return Status::Ok();
}

// Branches the planner placed as channel slices are already in place; the others are copied.
ScratchRequest Scratch(const Model&, const fb::Operator&, const kernels::KernelScratch&) { return {false, 0}; }

void Run(const Interpreter& interpreter, const fb::Operator& op, const kernels::Workspace& /*workspace*/) {
  const int32_t output = op.outputs()->Get(0);
  const kernels::Int8View whole = interpreter.OutputView(output);
  int32_t channel = 0;
  for (const int32_t input : *op.inputs()) {
    const kernels::ConstInt8View source = interpreter.InputView(input);
    if (interpreter.plan().slice_of(input) != output) {
      kernels::Int8View slice = whole;
      slice.data += channel;
      slice.channels = source.channels;
      interpreter.kernels().copy_channels(source, slice);
    }
    channel += source.channels;
  }
}

int64_t Macs(const Model&, const fb::Operator&) { return 0; }

// "4 inputs"
void Describe(const Model&, const fb::Operator& op, char* text, size_t size) {
  std::snprintf(text, size, "%" PRIu32 " inputs", op.inputs()->size());
}

bool HasKernels(const kernels::KernelTable& table) { return table.copy_channels != nullptr; }

}  // namespace

const OperatorDef kConcat = {"Concat",  StageBit(Stage::kBackbone), 0, false, Check, Scratch, Run, Macs, Describe,
                             HasKernels};

}  // namespace kestrel::ops
