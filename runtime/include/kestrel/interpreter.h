// The interpreter: runs a stage's operators through a KernelTable on the tensors a MemoryPlan
// placed. Each operator's unit (runtime/src/ops/) translates a verified operator into the
// kernels' plain parameters through the accessors below; nothing here checks anything
// (Model::Load did) and nothing can fail.
#ifndef KESTREL_INTERPRETER_H_
#define KESTREL_INTERPRETER_H_

#include <cstdint>

#include "kestrel/kernels/kernel_types.h"
#include "kestrel/memory_planner.h"
#include "kestrel/model.h"
#include "kestrel/worker_pool.h"

namespace kestrel {

// Called after every operator with the tensor it wrote (bit-exact comparisons of every layer
// against the trainer's integer reference use it). `data` holds the tensor's elements; for an NHWC
// tensor pixel (y, x) starts at element (y * width + x) * pixel_stride.
// `before_operator`, when set, is called just before each operator runs (per-operator timing:
// `kestrel bench`). An unset hook costs one predictable branch per operator.
struct OperatorObserver {
  void (*after_operator)(void* context, Stage stage, int32_t op_index, int32_t output_tensor, const void* data,
                         int32_t pixel_stride) = nullptr;
  void* context = nullptr;
  void (*before_operator)(void* context, Stage stage, int32_t op_index) = nullptr;
};

class Interpreter {
 public:
  // `model`, `plan`, `kernels` and `workers` must outlive the interpreter. `workers` (nullptr:
  // the calling thread only) lends threads to the kernels that split their work; the results
  // are the same bytes for every thread count.
  void Init(const Model& model, const MemoryPlan& plan, const kernels::KernelTable& kernels,
            WorkerPool* workers = nullptr);
  void set_observer(const OperatorObserver& observer) { observer_ = observer; }
  void RunStage(Stage stage) const;

  const Model& model() const { return *model_; }
  const MemoryPlan& plan() const { return *plan_; }
  const kernels::KernelTable& kernels() const { return *kernels_; }
  WorkerPool* workers() const { return workers_; }
  // The memory of tensor `index`: the model's bytes for a constant, the arena otherwise.
  const uint8_t* tensor_data(int32_t index) const;
  // An NHWC tensor as the kernels read and write it (the plan's pixel stride).
  kernels::ConstInt8View InputView(int32_t index) const;
  kernels::Int8View OutputView(int32_t index) const;

 private:
  const Model* model_ = nullptr;
  const MemoryPlan* plan_ = nullptr;
  const kernels::KernelTable* kernels_ = nullptr;
  WorkerPool* workers_ = nullptr;
  OperatorObserver observer_;
};

}  // namespace kestrel

#endif  // KESTREL_INTERPRETER_H_
