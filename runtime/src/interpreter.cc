#include "kestrel/interpreter.h"

#include <cstdint>

#include "kestrel/schema/kestrel_model_generated.h"
#include "ops/operator.h"

namespace kestrel {

// Requantization arrays, int32 weights data and every tensor are read in place from the file:
// the format is little endian.
static_assert(FLATBUFFERS_LITTLEENDIAN, "Kestrel models are little endian; this target is not");

void Interpreter::Init(const Model& model, const MemoryPlan& plan, const kernels::KernelTable& kernels,
                       WorkerPool* workers) {
  model_ = &model;
  plan_ = &plan;
  kernels_ = &kernels;
  workers_ = workers;
}

const uint8_t* Interpreter::tensor_data(int32_t index) const {
  const uint8_t* constant = model_->constant_data(index);
  return constant != nullptr ? constant : plan_->tensor_data(index);
}

kernels::ConstInt8View Interpreter::InputView(int32_t index) const {
  const auto& shape = *model_->tensor(index).shape();
  kernels::ConstInt8View view;
  view.data = reinterpret_cast<const int8_t*>(tensor_data(index));
  view.height = shape.Get(1);
  view.width = shape.Get(2);
  view.channels = shape.Get(3);
  view.pixel_stride = plan_->pixel_stride(index);
  return view;
}

kernels::Int8View Interpreter::OutputView(int32_t index) const {
  const auto& shape = *model_->tensor(index).shape();
  kernels::Int8View view;
  view.data = reinterpret_cast<int8_t*>(plan_->tensor_data(index));
  view.height = shape.Get(1);
  view.width = shape.Get(2);
  view.channels = shape.Get(3);
  view.pixel_stride = plan_->pixel_stride(index);
  return view;
}

void Interpreter::RunStage(Stage stage) const {
  int32_t first_step = 0;  // the plan numbers operators over all stages in execution order
  for (int s = 0; s < static_cast<int>(stage); ++s) first_step += model_->operator_count(static_cast<Stage>(s));
  for (int32_t i = 0; i < model_->operator_count(stage); ++i) {
    const fb::Operator& op = model_->op(stage, i);
    if (observer_.before_operator != nullptr) observer_.before_operator(observer_.context, stage, i);
    kernels::Workspace workspace = plan_->workspace(first_step + i);
    workspace.workers = workers_;
    ops::OperatorDefOf(op.options_type())->run(*this, op, workspace);
    if (observer_.after_operator != nullptr) {
      const int32_t output = op.outputs()->Get(0);
      observer_.after_operator(observer_.context, stage, i, output, plan_->tensor_data(output),
                               plan_->pixel_stride(output));
    }
  }
}

}  // namespace kestrel
