// Pool2D: max or average pooling of an int8 NHWC tensor, keeping its quantization; average
// pooling divides by the window inside the input (docs/integer-arithmetic.md, "Pooling").
#include <cinttypes>
#include <cstdio>

#include "kestrel/kernels/kernel_types.h"
#include "kestrel/output_shapes.h"
#include "ops/operator.h"
#include "ops/operator_text.h"

namespace kestrel::ops {
namespace {

using Operand = OperatorChecker::Operand;

constexpr int64_t kMaxPoolWindow = int64_t{1} << 23;  // reference.h: the int32 window sum cannot overflow

using PoolKernelFunction = decltype(kernels::KernelTable::max_pool2d);

// The kernel of pool kind `kind`; nullptr for a value outside the enum.
PoolKernelFunction PoolKernel(const kernels::KernelTable& table, fb::PoolKind kind) {
  switch (kind) {
    case fb::PoolKind::MAXIMUM:
      return table.max_pool2d;
    case fb::PoolKind::AVERAGE:
      return table.average_pool2d;
  }
  return nullptr;
}

// "max", "avg"; nullptr for a value outside the enum.
const char* PoolKindShortName(fb::PoolKind kind) {
  switch (kind) {
    case fb::PoolKind::MAXIMUM:
      return "max";
    case fb::PoolKind::AVERAGE:
      return "avg";
  }
  return nullptr;
}

Status Check(OperatorChecker& c, const OpRef& op) {
  const fb::Pool2DOptions& o = *op.op->options_as_Pool2DOptions();
  const int32_t in = op.input(0), out = op.output();
  if (PoolKindShortName(o.kind()) == nullptr) {
    return c.OpError(op, "unknown pool kind %d", static_cast<int>(o.kind()));
  }
  if (o.filter_h() < 1 || o.filter_w() < 1 || int64_t{o.filter_h()} * o.filter_w() > kMaxPoolWindow) {
    return c.OpError(op, "filter %" PRId32 "x%" PRId32 ": sides must be >= 1 and the window at most 2^23 elements",
                     o.filter_h(), o.filter_w());
  }
  KESTREL_RETURN_IF_ERROR(c.CheckWindowGeometry(op, "filter", o.filter_h(), o.filter_w(), o.stride_h(), o.stride_w(),
                                                o.pad_top(), o.pad_bottom(), o.pad_left(), o.pad_right()));
  KESTREL_RETURN_IF_ERROR(c.ExpectActivationInput(op, "input", in));
  KESTREL_RETURN_IF_ERROR(c.ExpectImage(op, "input", in));
  KESTREL_RETURN_IF_ERROR(c.ExpectOutput(op, out));
  KESTREL_RETURN_IF_ERROR(c.ExpectImage(op, "output", out));
  const Dims x = DimsOf(c.T(in));
  Dims expected = x;
  expected.d[1] = PoolOutputSize(x.d[1], o.filter_h(), o.stride_h(), o.pad_top(), o.pad_bottom(), o.ceil_mode());
  expected.d[2] = PoolOutputSize(x.d[2], o.filter_w(), o.stride_w(), o.pad_left(), o.pad_right(), o.ceil_mode());
  if (expected.d[1] < 1 || expected.d[2] < 1) {
    return c.OpError(op, "the %" PRId32 "x%" PRId32 " filter does not fit the padded %lldx%lld input", o.filter_h(),
                     o.filter_w(), static_cast<long long>(x.d[1]), static_cast<long long>(x.d[2]));
  }
  KESTREL_RETURN_IF_ERROR(c.ExpectShape(op, "output", out, expected));
  return c.ExpectSameQuantization(op, "output", out, in, "pools keep the input's quantization");
}

ScratchRequest Scratch(const Model&, const fb::Operator&, const kernels::KernelScratch&) { return {true, 0}; }

void Run(const Interpreter& interpreter, const fb::Operator& op, const kernels::Workspace& workspace) {
  const fb::Pool2DOptions& o = *op.options_as_Pool2DOptions();
  kernels::Pool2DParams params;
  params.filter_h = o.filter_h();
  params.filter_w = o.filter_w();
  params.stride_h = o.stride_h();
  params.stride_w = o.stride_w();
  params.pad_top = o.pad_top();
  params.pad_left = o.pad_left();
  params.workspace = workspace;
  PoolKernel(interpreter.kernels(), o.kind())(params, interpreter.InputView(op.inputs()->Get(0)),
                                              interpreter.OutputView(op.outputs()->Get(0)));
}

int64_t Macs(const Model&, const fb::Operator&) { return 0; }

// "max 3x3/2 ceil"
void Describe(const Model&, const fb::Operator& op, char* text, size_t size) {
  const fb::Pool2DOptions& o = *op.options_as_Pool2DOptions();
  char pads[48];
  PadText(o.pad_top(), o.pad_bottom(), o.pad_left(), o.pad_right(), pads, sizeof pads);
  std::snprintf(text, size, "%s %" PRId32 "x%" PRId32 "/%" PRId32 "%s%s", PoolKindShortName(o.kind()), o.filter_h(),
                o.filter_w(), o.stride_h(), pads, o.ceil_mode() ? " ceil" : "");
}

// One kernel for every pool kind of the schema.
bool HasKernels(const kernels::KernelTable& table) {
  for (const fb::PoolKind kind : fb::EnumValuesPoolKind()) {
    if (PoolKernel(table, kind) == nullptr) return false;
  }
  return true;
}

}  // namespace

const OperatorDef kPool2D = {"Pool2D",  StageBit(Stage::kBackbone), 1, true, Check, Scratch, Run, Macs, Describe,
                             HasKernels};

}  // namespace kestrel::ops
