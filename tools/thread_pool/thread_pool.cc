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
  next_.assign(static_cast<size_t>(threads), 0);
  end_.assign(static_cast<size_t>(threads), 0);
  workers_.reserve(static_cast<size_t>(threads - 1));
  for (int32_t slot = 1; slot < threads; ++slot) workers_.emplace_back([this, slot] { WorkerLoop(slot); });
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
    const int64_t slots = static_cast<int64_t>(next_.size());
    for (int64_t s = 0; s < slots; ++s) {
      next_[size_t(s)] = static_cast<int32_t>(count * s / slots);
      end_[size_t(s)] = static_cast<int32_t>(count * (s + 1) / slots);
    }
    unfinished_.store(count, std::memory_order_relaxed);
    generation_.store(generation, std::memory_order_release);
  }
  wake_.notify_all();
  RunTasks(generation, 0);
  while (unfinished_.load(std::memory_order_acquire) != 0) std::this_thread::yield();
}

void ThreadPool::RunTasks(uint32_t generation, int32_t slot) {
  const int32_t slots = static_cast<int32_t>(next_.size());
  for (;;) {
    Task task = nullptr;
    void* context = nullptr;
    int32_t index = -1;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      // A worker that arrives after its job finished finds a newer generation (or no task left).
      if (generation_.load(std::memory_order_relaxed) != generation) return;
      // Its own share first, then the others' in turn.
      for (int32_t i = 0; i < slots && index < 0; ++i) {
        const size_t s = static_cast<size_t>((slot + i) % slots);
        if (next_[s] < end_[s]) index = next_[s]++;
      }
      if (index < 0) return;
      task = task_;
      context = context_;
    }
    task(context, index);
    unfinished_.fetch_sub(1, std::memory_order_acq_rel);
  }
}

void ThreadPool::WorkerLoop(int32_t slot) {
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
    RunTasks(generation, slot);
  }
}

}  // namespace kestrel::tools
