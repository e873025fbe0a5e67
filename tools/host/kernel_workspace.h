// KernelWorkspace: the scratch a kernel table's kernels need, for a program that calls them
// directly instead of through a session (the kernel tests and bench/kernel_bench.cc). A session's
// kernels get theirs from the memory planner, in the arena; this one is on the heap, laid out the
// same way (kestrel/kernels/kernel_types.h, Workspace).
#ifndef KESTREL_TOOLS_HOST_KERNEL_WORKSPACE_H_
#define KESTREL_TOOLS_HOST_KERNEL_WORKSPACE_H_

#include <cstddef>
#include <cstdint>
#include <vector>

#include "kestrel/kernels/kernel_types.h"
#include "kestrel/worker_pool.h"

namespace kestrel::host {

class KernelWorkspace {
 public:
  // Task slots for every thread of `workers` (one without), and the LSTM cell's gate rows for
  // `lstm_units` units.
  KernelWorkspace(const kernels::KernelTable& table, WorkerPool* workers, int32_t lstm_units = 0) {
    const size_t threads = workers != nullptr ? static_cast<size_t>(workers->thread_count()) : 1;
    const size_t tasks = threads * table.scratch.task_bytes;
    const size_t shared = static_cast<size_t>(4 * lstm_units) * table.scratch.lstm_gate_row_bytes;
    storage_.resize(kAlignment + tasks + shared);
    const uintptr_t start = reinterpret_cast<uintptr_t>(storage_.data());
    uint8_t* const aligned = storage_.data() + (kAlignment - start % kAlignment) % kAlignment;
    workspace_.workers = workers;
    workspace_.tasks = aligned;
    workspace_.task_bytes = table.scratch.task_bytes;
    workspace_.shared = aligned + tasks;
  }
  KernelWorkspace(const KernelWorkspace&) = delete;
  KernelWorkspace& operator=(const KernelWorkspace&) = delete;

  const kernels::Workspace& get() const { return workspace_; }

 private:
  static constexpr size_t kAlignment = 64;  // the task slots' alignment
  std::vector<uint8_t> storage_;
  kernels::Workspace workspace_;
};

}  // namespace kestrel::host

#endif  // KESTREL_TOOLS_HOST_KERNEL_WORKSPACE_H_
