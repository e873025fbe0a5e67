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

void Interpreter::RunOperator(Stage stage, int32_t first_step, int32_t step,
                              const kernels::Workspace& workspace) const {
  const int32_t i = step - first_step;
  const fb::Operator& op = model_->op(stage, i);
  if (observer_.before_operator != nullptr) observer_.before_operator(observer_.context, stage, i);
  ops::OperatorDefOf(op.options_type())->run(*this, op, workspace);
  if (observer_.after_operator != nullptr) {
    const int32_t output = op.outputs()->Get(0);
    observer_.after_operator(observer_.context, stage, i, output, plan_->tensor_data(output),
                             plan_->pixel_stride(output));
  }
}

namespace {

// A parallel section as its tasks see it: task t runs the t-th chain of the plan's list.
struct SectionJob {
  const Interpreter* interpreter;
  Stage stage;
  int32_t first_step;  // the stage's
  int32_t begin;       // the section's
};

// The section's scratch block as one thread's: its slot, on which the kernel runs alone.
kernels::Workspace ThreadWorkspace(const MemoryPlan& plan, int32_t section_begin, int32_t thread) {
  kernels::Workspace workspace = plan.workspace(section_begin);
  if (workspace.tasks != nullptr) workspace.tasks = workspace.TaskScratch(thread);
  return workspace;
}

}  // namespace

void Interpreter::RunChain(void* context, int32_t index, int32_t thread) {
  const SectionJob& job = *static_cast<const SectionJob*>(context);
  const MemoryPlan& plan = *job.interpreter->plan_;
  int32_t chain = plan.first_chain(job.begin);
  for (int32_t k = 0; k < index; ++k) chain = plan.next_chain(chain);
  const kernels::Workspace workspace = ThreadWorkspace(plan, job.begin, thread);
  for (int32_t step = chain; step < plan.chain_end(chain); ++step) {
    job.interpreter->RunOperator(job.stage, job.first_step, step, workspace);
  }
}

void Interpreter::RunStage(Stage stage) const {
  int32_t first_step = 0;  // the plan numbers operators over all stages in execution order
  for (int s = 0; s < static_cast<int>(stage); ++s) first_step += model_->operator_count(static_cast<Stage>(s));
  const int32_t end_step = first_step + model_->operator_count(stage);
  const bool observed = observer_.before_operator != nullptr || observer_.after_operator != nullptr;
  for (int32_t step = first_step; step < end_step;) {
    const int32_t section_end = plan_->section_end(step);
    if (section_end < 0) {
      kernels::Workspace workspace = plan_->workspace(step);
      workspace.workers = workers_;
      RunOperator(stage, first_step, step, workspace);
      ++step;
      continue;
    }
    if (observed || workers_ == nullptr) {
      // Observers see the operators in order, one at a time.
      const kernels::Workspace workspace = ThreadWorkspace(*plan_, step, 0);
      for (int32_t s = step; s < section_end; ++s) RunOperator(stage, first_step, s, workspace);
      step = section_end;
      continue;
    }
    SectionJob job{this, stage, first_step, step};
    int32_t chains = 0;
    for (int32_t chain = plan_->first_chain(step); chain >= 0; chain = plan_->next_chain(chain)) ++chains;
    workers_->ParallelFor(chains, &Interpreter::RunChain, &job);
    step = section_end;
  }
}

}  // namespace kestrel
