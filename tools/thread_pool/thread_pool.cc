#include "tools/thread_pool/thread_pool.h"

#include <chrono>
#include <stdexcept>
#include <string>

namespace kestrel::tools {
namespace {

// How long an idle worker spins before it sleeps: longer than the gap between two operators.
constexpr std::chrono::microseconds kSpinBeforeSleep{500};

}  // namespace

ThreadPool::ThreadPool(int32_t threads) {
  if (threads < 1) throw std::invalid_argument("ThreadPool: threads must be >= 1, got " + std::to_string(threads));
  workers_.reserve(static_cast<size_t>(threads - 1));
  for (int32_t i = 1; i < threads; ++i) workers_.emplace_back([this] { WorkerLoop(); });
}

ThreadPool::~ThreadPool() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stop_ = true;
  }
  wake_.notify_all();
  for (std::thread& worker : workers_) worker.join();
}

void ThreadPool::ParallelFor(int32_t count, Task task, void* context) {
  if (count <= 0) return;
  if (workers_.empty() || count == 1) {
    for (int32_t i = 0; i < count; ++i) task(context, i);
    return;
  }
  uint32_t generation = 0;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    generation = generation_.load(std::memory_order_relaxed) + 1;
    task_ = task;
    context_ = context;
    count_ = count;
    next_ = 0;
    unfinished_.store(count, std::memory_order_relaxed);
    generation_.store(generation, std::memory_order_release);
  }
  wake_.notify_all();
  RunTasks(generation);
  while (unfinished_.load(std::memory_order_acquire) != 0) std::this_thread::yield();
}

void ThreadPool::RunTasks(uint32_t generation) {
  for (;;) {
    Task task = nullptr;
    void* context = nullptr;
    int32_t index = 0;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      // A worker that arrives after its job finished finds a newer generation (or no task left).
      if (generation_.load(std::memory_order_relaxed) != generation || next_ >= count_) return;
      index = next_++;
      task = task_;
      context = context_;
    }
    task(context, index);
    unfinished_.fetch_sub(1, std::memory_order_acq_rel);
  }
}

void ThreadPool::WorkerLoop() {
  uint32_t seen = 0;
  for (;;) {
    const auto spin_until = std::chrono::steady_clock::now() + kSpinBeforeSleep;
    uint32_t generation = generation_.load(std::memory_order_acquire);
    while (generation == seen && std::chrono::steady_clock::now() < spin_until) {
      std::this_thread::yield();
      generation = generation_.load(std::memory_order_acquire);
    }
    if (generation == seen) {
      std::unique_lock<std::mutex> lock(mutex_);
      wake_.wait(lock, [&] { return stop_ || generation_.load(std::memory_order_acquire) != seen; });
      if (stop_) return;
      generation = generation_.load(std::memory_order_acquire);
    }
    seen = generation;
    RunTasks(generation);
  }
}

}  // namespace kestrel::tools
