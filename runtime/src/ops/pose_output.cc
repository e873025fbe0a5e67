// PoseOutput: the readout's int32 position and orientation as the pose the session returns
// (metres in Q15.16, a unit quaternion in Q1.30); the last operator of head_readout.
#include <cinttypes>
#include <cmath>
#include <cstdio>

#include "kestrel/kernels/kernel_types.h"
#include "kestrel/kernels/reference.h"
#include "kestrel/output_shapes.h"
#include "ops/operator.h"

namespace kestrel::ops {
namespace {

using Operand = OperatorChecker::Operand;

Status Check(OperatorChecker& c, const OpRef& op) {
  const fb::PoseOutputOptions& o = *op.op->options_as_PoseOutputOptions();
  const int32_t position = op.input(0), orientation = op.input(1), out = op.output();
  int64_t size = 3;
  for (const int32_t in : {position, orientation}) {
    const char* role = in == position ? "position" : "orientation";
    KESTREL_RETURN_IF_ERROR(c.ExpectActivationInput(op, role, in));
    KESTREL_RETURN_IF_ERROR(c.ExpectType(op, role, in, fb::ElementType::INT32));
    KESTREL_RETURN_IF_ERROR(c.ExpectPerTensorQuantization(op, role, in));
    Dims expected;
    expected.rank = 2;
    expected.d[0] = 1;
    expected.d[1] = size;
    KESTREL_RETURN_IF_ERROR(c.ExpectShape(op, role, in, expected));
    size = 4;
  }
  KESTREL_RETURN_IF_ERROR(c.ExpectOutput(op, out));
  KESTREL_RETURN_IF_ERROR(c.ExpectType(op, "output", out, fb::ElementType::INT32));
  Dims expected;
  expected.rank = 2;
  expected.d[0] = 1;
  expected.d[1] = kernels::kPoseOutputSize;
  KESTREL_RETURN_IF_ERROR(c.ExpectShape(op, "output", out, expected));
  const double position_scale = Scale(c.T(position));
  return c.CheckRequant(op, "position_requant", o.position_requant(), 1, false,
                        position_scale * std::ldexp(1.0, kernels::kPositionFractionBits), nullptr);
}

ScratchRequest Scratch(const Model&, const fb::Operator&, const kernels::KernelScratch&) { return {false, 0}; }

void Run(const Interpreter& interpreter, const fb::Operator& op, const kernels::Workspace& /*workspace*/) {
  const fb::PoseOutputOptions& o = *op.options_as_PoseOutputOptions();
  kernels::PoseOutputParams params;
  params.position_multiplier = o.position_requant()->multiplier()->Get(0);
  params.position_shift = o.position_requant()->shift()->Get(0);
  interpreter.kernels().pose_output(params,
                                    reinterpret_cast<const int32_t*>(interpreter.tensor_data(op.inputs()->Get(0))),
                                    reinterpret_cast<const int32_t*>(interpreter.tensor_data(op.inputs()->Get(1))),
                                    reinterpret_cast<int32_t*>(interpreter.plan().tensor_data(op.outputs()->Get(0))));
}

int64_t Macs(const Model&, const fb::Operator&) { return 0; }

void Describe(const Model&, const fb::Operator&, char* text, size_t size) { std::snprintf(text, size, "%s", ""); }

bool HasKernels(const kernels::KernelTable& table) { return table.pose_output != nullptr; }

}  // namespace

const OperatorDef kPoseOutput = {"PoseOutput", StageBit(Stage::kReadout), 2, false, Check, Scratch, Run, Macs, Describe,
                                 HasKernels};

}  // namespace kestrel::ops
