// ThreadPool: the host's kestrel::WorkerPool, built on std::thread, for the tools, tests and
// benchmarks (the runtime itself never creates threads; kestrel/worker_pool.h).
//
// thread_count() - 1 worker threads plus the caller share each ParallelFor's tasks. Each thread
// owns a contiguous share of the task indices (the caller the first) and runs it in order, then
// takes what is left of the others' shares. Kernels number their tasks so that neighbouring
// indices touch neighbouring memory (rows of an image), so consecutive operators give each thread
// the data it has just written in its own cache; taking the others' leftovers keeps a thread that
// was held up by something else on its core from holding the whole operator up.
//
// An operator takes tens of microseconds on two threads, so the hand-over must cost well under
// one: tasks are claimed with a compare-and-swap on the share's counter (no lock, which would put
// a contended thread to sleep in the kernel), and idle workers spin on the job generation for a
// while (operators follow each other within microseconds) before they sleep on a condition
// variable.
#ifndef KESTREL_TOOLS_HOST_THREAD_POOL_H_
#define KESTREL_TOOLS_HOST_THREAD_POOL_H_

#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <memory>
#include <mutex>
#include <thread>
#include <vector>

#include "kestrel/worker_pool.h"

namespace kestrel::host {

class ThreadPool final : public WorkerPool {
 public:
  // `threads` >= 1 counts the caller: ThreadPool(1) runs everything on the calling thread.
  // Throws std::runtime_error, after joining the threads it started, when the system refuses one.
  explicit ThreadPool(int32_t threads);
  ~ThreadPool();
  ThreadPool(const ThreadPool&) = delete;
  ThreadPool& operator=(const ThreadPool&) = delete;

  void ParallelFor(int32_t count, Task task, void* context) override;
  int32_t thread_count() const override { return static_cast<int32_t>(workers_.size()) + 1; }

 private:
  void Stop();  // wakes and joins the workers
  // One thread's share of the current job: `claim` holds the job's generation in its high 32 bits
  // and the next unclaimed index in its low 32, so a worker still holding an older generation can
  // never claim a task of a newer job. On its own cache line: the threads claim concurrently.
  struct alignas(64) Share {
    std::atomic<uint64_t> claim{0};
    std::atomic<int32_t> end{0};
  };

  void WorkerLoop(int32_t slot);
  // Runs tasks of job `generation`, share `slot` first, until none is left to claim.
  void RunTasks(uint32_t generation, int32_t slot);
  bool Claim(uint32_t generation, int32_t slot, int32_t* index);
  // Spins until the generation differs from `seen` or the spin time is over; returns it.
  uint32_t SpinForJob(uint32_t seen) const;

  std::vector<std::thread> workers_;
  std::unique_ptr<Share[]> shares_;  // thread_count() entries: 0 is the caller, i is worker i - 1
  // The current job: written by ParallelFor before it publishes the generation (release).
  std::atomic<Task> task_{nullptr};
  std::atomic<void*> context_{nullptr};
  std::atomic<uint32_t> generation_{0};
  std::atomic<int32_t> unfinished_{0};  // tasks of the current job not finished yet
  // Sleeping workers: ParallelFor wakes them through wake_ only when sleepers_ > 0.
  std::atomic<int32_t> sleepers_{0};
  std::atomic<bool> stop_{false};
  std::mutex mutex_;
  std::condition_variable wake_;
};

}  // namespace kestrel::host

#endif  // KESTREL_TOOLS_HOST_THREAD_POOL_H_
