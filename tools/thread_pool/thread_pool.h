// ThreadPool: the host's kestrel::WorkerPool, built on std::thread, for the tools, tests and
// benchmarks (the runtime itself never creates threads; kestrel/worker_pool.h).
//
// thread_count() - 1 worker threads plus the caller share each ParallelFor's tasks. Each thread
// owns a contiguous share of the task indices (the caller the first) and runs it in order, then
// takes what is left of the others' shares, one task at a time under a mutex (a few tens of claims
// per operator). Kernels number their tasks so that neighbouring indices touch neighbouring
// memory (rows of an image), so consecutive operators give each thread the data it has just
// written in its own cache; the stealing keeps a thread that was held up by something else on its
// core from holding the others up. Between calls the workers spin for a short while (operators
// follow each other within microseconds), then sleep until the next.
#ifndef KESTREL_TOOLS_THREAD_POOL_THREAD_POOL_H_
#define KESTREL_TOOLS_THREAD_POOL_THREAD_POOL_H_

#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <mutex>
#include <thread>
#include <vector>

#include "kestrel/worker_pool.h"

namespace kestrel::tools {

class ThreadPool final : public WorkerPool {
 public:
  // `threads` >= 1 counts the caller: ThreadPool(1) runs everything on the calling thread.
  explicit ThreadPool(int32_t threads);
  ~ThreadPool();
  ThreadPool(const ThreadPool&) = delete;
  ThreadPool& operator=(const ThreadPool&) = delete;

  void ParallelFor(int32_t count, Task task, void* context) override;
  int32_t thread_count() const override { return static_cast<int32_t>(workers_.size()) + 1; }

 private:
  void WorkerLoop(int32_t slot);
  // Runs tasks of job `generation`, slot `slot`'s share first, until none is left to claim.
  void RunTasks(uint32_t generation, int32_t slot);

  std::vector<std::thread> workers_;
  std::mutex mutex_;
  std::condition_variable wake_;
  // The current job, guarded by mutex_; generation_ is also read without it by spinning workers.
  bool stop_ = false;
  std::atomic<uint32_t> generation_{0};
  Task task_ = nullptr;
  void* context_ = nullptr;
  // Per thread slot (0: the caller, i: worker i - 1): the next unclaimed task of its share and the
  // end of the share.
  std::vector<int32_t> next_;
  std::vector<int32_t> end_;
  // Tasks of the current job not finished yet; ParallelFor returns when it reaches 0.
  std::atomic<int32_t> unfinished_{0};
};

}  // namespace kestrel::tools

#endif  // KESTREL_TOOLS_THREAD_POOL_THREAD_POOL_H_
