// Running an operator's tasks on the caller's WorkerPool, or inline without one.
#ifndef KESTREL_KERNELS_OPTIMIZED_PARALLEL_H_
#define KESTREL_KERNELS_OPTIMIZED_PARALLEL_H_

#include <cstdint>

#include "kestrel/worker_pool.h"

namespace kestrel::kernels::optimized {
namespace {  // internal linkage: every ISA translation unit keeps its own copy (see conv_driver.h)

// Below this many multiply-adds (or element operations for pools) an operator runs on the
// calling thread: waking a worker costs more than it saves.
constexpr int64_t kMinParallelWork = int64_t{1} << 18;

// Tasks per thread: more than one, so that a thread slowed by something else on its core does
// not hold the others up at the end of the operator.
constexpr int32_t kTasksPerThread = 4;

inline int32_t ThreadCount(WorkerPool* workers, int64_t work) {
  if (workers == nullptr || work < kMinParallelWork) return 1;
  const int32_t threads = workers->thread_count();
  return threads > 1 ? threads : 1;
}

inline void RunTasks(WorkerPool* workers, int32_t count, WorkerPool::Task task, void* context) {
  if (workers == nullptr || count <= 1) {
    for (int32_t i = 0; i < count; ++i) task(context, i, 0);
  } else {
    workers->ParallelFor(count, task, context);
  }
}

// [begin, end) of part `part` when `total` items are cut into `parts` nearly equal parts.
struct Range {
  int64_t begin;
  int64_t end;
};
inline Range PartOf(int64_t total, int64_t parts, int64_t part) {
  return Range{total * part / parts, total * (part + 1) / parts};
}

}  // namespace
}  // namespace kestrel::kernels::optimized

#endif  // KESTREL_KERNELS_OPTIMIZED_PARALLEL_H_
