#include "tools/host/thread_pool.h"

#include <chrono>
#include <stdexcept>
#include <string>
#include <system_error>

#if defined(__x86_64__) || defined(__i386__)
#include <immintrin.h>
#endif

namespace kestrel::host {
namespace {

// How long an idle worker spins before it sleeps: longer than the gap between two operators.
constexpr std::chrono::microseconds kSpinBeforeSleep{500};
// How many pause steps the caller waits for the others' last tasks before it yields its core.
constexpr int kSpinsBeforeYield = 1 << 14;

// A polite busy-wait step: tells the core (and its hyper-thread sibling) that this is a spin.
inline void CpuRelax() {
#if defined(__x86_64__) || defined(__i386__)
  _mm_pause();
#elif defined(__aarch64__)
  asm volatile("yield");
#else
  std::this_thread::yield();
#endif
}

uint64_t ClaimWord(uint32_t generation, int32_t index) {
  return (uint64_t{generation} << 32) | static_cast<uint32_t>(index);
}

}  // namespace

ThreadPool::ThreadPool(int32_t threads) : shares_(new Share[threads < 1 ? 1 : threads]) {
  if (threads < 1) throw std::invalid_argument("ThreadPool: threads must be >= 1, got " + std::to_string(threads));
  workers_.reserve(static_cast<size_t>(threads - 1));
  try {
    for (int32_t slot = 1; slot < threads; ++slot) workers_.emplace_back([this, slot] { WorkerLoop(slot); });
  } catch (const std::system_error& e) {
    // The system refused a thread: the started ones wait on wake_, whose destruction would then
    // block for ever (and their std::thread objects would terminate the process), so stop and
    // join them before saying so.
    const size_t started = workers_.size();
    Stop();
    throw std::runtime_error("ThreadPool: the system refused thread " + std::to_string(started + 2) + " of " +
                             std::to_string(threads) + " (" + e.what() + ")");
  }
}

void ThreadPool::Stop() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stop_.store(true);
  }
  wake_.notify_all();
  for (std::thread& worker : workers_) worker.join();
  workers_.clear();
}

ThreadPool::~ThreadPool() { Stop(); }

void ThreadPool::ParallelFor(int32_t count, Task task, void* context) {
  if (count <= 0) return;
  if (workers_.empty() || count == 1) {
    for (int32_t i = 0; i < count; ++i) task(context, i, 0);
    return;
  }
  // The previous job has finished (ParallelFor returned), so no task of it can still be claimed:
  // the fields can be rewritten. A worker that still holds the old generation fails its claims.
  const uint32_t generation = generation_.load(std::memory_order_relaxed) + 1;
  task_.store(task, std::memory_order_relaxed);
  context_.store(context, std::memory_order_relaxed);
  unfinished_.store(count, std::memory_order_relaxed);
  const int64_t slots = thread_count();
  for (int64_t s = 0; s < slots; ++s) {
    // The claim word first, then the end (release): a worker that still holds the old generation
    // and reads the new end (acquire, in Claim) then finds the claim word changed.
    shares_[s].claim.store(ClaimWord(generation, static_cast<int32_t>(count * s / slots)), std::memory_order_relaxed);
    shares_[s].end.store(static_cast<int32_t>(count * (s + 1) / slots), std::memory_order_release);
  }
  generation_.store(generation, std::memory_order_seq_cst);  // publishes everything above
  if (sleepers_.load(std::memory_order_seq_cst) > 0) {
    std::lock_guard<std::mutex> lock(mutex_);
    wake_.notify_all();
  }
  RunTasks(generation, 0);
  // The others' last tasks: spin briefly, then give the core away (a worker may have lost its).
  for (int spins = 0; unfinished_.load(std::memory_order_acquire) != 0; ++spins) {
    if (spins < kSpinsBeforeYield) {
      CpuRelax();
    } else {
      std::this_thread::yield();
    }
  }
}

bool ThreadPool::Claim(uint32_t generation, int32_t slot, int32_t* index) {
  Share& share = shares_[slot];
  uint64_t word = share.claim.load(std::memory_order_relaxed);
  for (;;) {
    if (static_cast<uint32_t>(word >> 32) != generation) return false;
    const int32_t next = static_cast<int32_t>(static_cast<uint32_t>(word));
    // If this is a newer job's end, its claim word was stored before it (see ParallelFor), so
    // the compare-and-swap below fails.
    if (next >= share.end.load(std::memory_order_acquire)) return false;
    if (share.claim.compare_exchange_weak(word, word + 1, std::memory_order_acquire, std::memory_order_relaxed)) {
      *index = next;
      return true;
    }
  }
}

void ThreadPool::RunTasks(uint32_t generation, int32_t slot) {
  // Read after the generation was acquired; valid for as long as claims of it succeed.
  const Task task = task_.load(std::memory_order_relaxed);
  void* const context = context_.load(std::memory_order_relaxed);
  const int32_t slots = thread_count();
  int32_t finished = 0;
  for (int32_t i = 0; i < slots; ++i) {
    const int32_t victim = (slot + i) % slots;  // its own share first, then the others' in turn
    int32_t index = 0;
    while (Claim(generation, victim, &index)) {
      task(context, index, slot);
      ++finished;
    }
  }
  // One update for all of them: every update moves the counter's cache line between cores.
  if (finished > 0) unfinished_.fetch_sub(finished, std::memory_order_acq_rel);
}

uint32_t ThreadPool::SpinForJob(uint32_t seen) const {
  const auto spin_until = std::chrono::steady_clock::now() + kSpinBeforeSleep;
  for (;;) {
    for (int i = 0; i < 64; ++i) {
      const uint32_t generation = generation_.load(std::memory_order_acquire);
      if (generation != seen) return generation;
      CpuRelax();
    }
    if (stop_.load(std::memory_order_relaxed) || std::chrono::steady_clock::now() >= spin_until) return seen;
  }
}

void ThreadPool::WorkerLoop(int32_t slot) {
  uint32_t seen = 0;
  for (;;) {
    uint32_t generation = SpinForJob(seen);
    if (generation == seen) {
      std::unique_lock<std::mutex> lock(mutex_);
      // sleepers_ goes up before the generation is read again (both sequentially consistent),
      // and ParallelFor stores the generation before it reads sleepers_: one of the two sees the
      // other, so a job is never published to a sleeper without a notify.
      sleepers_.fetch_add(1, std::memory_order_seq_cst);
      wake_.wait(lock, [&] {
        return stop_.load(std::memory_order_relaxed) || generation_.load(std::memory_order_seq_cst) != seen;
      });
      sleepers_.fetch_sub(1, std::memory_order_seq_cst);
      if (stop_.load(std::memory_order_relaxed)) return;
      generation = generation_.load(std::memory_order_acquire);
    }
    seen = generation;
    RunTasks(generation, slot);
  }
}

}  // namespace kestrel::host
