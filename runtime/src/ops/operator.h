// An operator of the model format, in one place: its traits (where it may stand, how many inputs
// it takes, whether the planner may place its output inside a concat's), its semantic checks, the
// translation of a verified operator into kernel parameters, its cost and its description. One
// unit per operator (ops/<operator>.cc) defines its OperatorDef; OperatorDefOf below is the one
// switch over the schema's operator union, so a new union member fails to compile until it has a
// definition (docs/adding-an-operator.md). The verifier, the interpreter, the planner, the model
// statistics and `kestrel inspect` consult it, and nothing else switches over the operator kind.
// Internal to the runtime.
#ifndef KESTREL_SRC_OPS_OPERATOR_H_
#define KESTREL_SRC_OPS_OPERATOR_H_

#include <cstddef>
#include <cstdint>

#include "kestrel/interpreter.h"
#include "kestrel/kernels/kernel_types.h"
#include "kestrel/model.h"
#include "kestrel/schema/kestrel_model_generated.h"
#include "ops/operator_checker.h"

namespace kestrel::ops {

// Bit (1 << Stage) per stage an operator may stand in.
constexpr uint8_t StageBit(Stage stage) { return static_cast<uint8_t>(1u << static_cast<uint8_t>(stage)); }

// What an operator's kernel asks of the arena for its step (the planner places it; the
// interpreter hands it over as a kernels::Workspace).
struct ScratchRequest {
  bool task_slots;        // its kernel runs tasks: one KernelScratch::task_bytes slot per thread
  uint64_t shared_bytes;  // for the kernel's calling thread (Workspace::shared)
};

struct OperatorDef {
  const char* name;  // "Conv2D", as messages and `kestrel inspect` print it
  uint8_t stages;    // StageBit of every stage it may stand in
  // Inputs it takes; 0: one or more (Concat).
  uint32_t input_count;
  // Its output may be placed as a channel slice of the concat that alone reads it (it writes
  // through an Int8View with a pixel stride).
  bool output_may_be_concat_slice;
  // Its own semantic checks, after the common ones (input and output indices in range, options
  // of its type present) have passed.
  Status (*check)(OperatorChecker& checker, const OpRef& op);
  // The scratch its kernel needs from a table with `scratch` (KernelTable::scratch).
  ScratchRequest (*scratch)(const Model& model, const fb::Operator& op, const kernels::KernelScratch& scratch);
  // Runs a verified operator: its kernel parameters from the model and `workspace` (the threads
  // and the scratch the planner placed for it), then the kernel table's entry.
  void (*run)(const Interpreter& interpreter, const fb::Operator& op, const kernels::Workspace& workspace);
  // Multiply-adds of one run (0 for operators without dot products).
  int64_t (*macs)(const Model& model, const fb::Operator& op);
  // What tells one operator of this kind from another ("3x3/2 pad 1 relu"); at most `size` bytes
  // with the terminating zero.
  void (*describe)(const Model& model, const fb::Operator& op, char* text, size_t size);
  // Whether `table` has every kernel the operator calls (an optimized table may point at a
  // reference kernel, but must say so by pointing at it).
  bool (*has_kernels)(const kernels::KernelTable& table);
};

// The definition of operator kind `type`; nullptr for NONE and for values outside the union.
const OperatorDef* OperatorDefOf(fb::OperatorOptions type);

extern const OperatorDef kConv2D;
extern const OperatorDef kPool2D;
extern const OperatorDef kConcat;
extern const OperatorDef kFullyConnected;
extern const OperatorDef kLstmCell;
extern const OperatorDef kPoseOutput;

}  // namespace kestrel::ops

#endif  // KESTREL_SRC_OPS_OPERATOR_H_
