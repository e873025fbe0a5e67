// WorkerPool: the runtime's only door to threads. The runtime never creates a thread or
// allocates; a caller that wants kernels to use several cores hands it an implementation of this
// interface (tools/host/thread_pool.h has one built on std::thread for the host).
//
// Kernels split an operator into tasks that write disjoint parts of the output, and every output
// element is computed by the same integer operations whichever task and thread computes it, so
// results are identical for every thread count and every task order.
#ifndef KESTREL_WORKER_POOL_H_
#define KESTREL_WORKER_POOL_H_

#include <cstdint>

namespace kestrel {

class WorkerPool {
 public:
  // `thread` says which of the pool's threads runs the task: a number in [0, thread_count()) that
  // no other task running at the same time has. Kernels use it to pick their thread's slot of
  // the scratch memory the planner placed in the arena (kernels::Workspace).
  using Task = void (*)(void* context, int32_t index, int32_t thread);

  // Runs task(context, i, thread) exactly once for every i in [0, count), on any of the pool's
  // threads (the caller's included), in any order and possibly at the same time; returns when all
  // have finished. Called from one thread at a time; a task never calls ParallelFor itself.
  virtual void ParallelFor(int32_t count, Task task, void* context) = 0;

  // How many tasks can run at the same time (>= 1): kernels size their split with it, and the
  // memory planner the scratch slots. It must not change while a session uses the pool.
  virtual int32_t thread_count() const = 0;

 protected:
  // Not deleted through this interface: the runtime owns no pool (and so needs no operator delete).
  ~WorkerPool() = default;
};

}  // namespace kestrel

#endif  // KESTREL_WORKER_POOL_H_
