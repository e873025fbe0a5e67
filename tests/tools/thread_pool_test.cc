// The host WorkerPool: every task runs exactly once per ParallelFor, on several threads when the
// pool has them, for any count, many calls in a row.
#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <cstdint>
#include <mutex>
#include <set>
#include <stdexcept>
#include <thread>
#include <vector>

#include "tools/thread_pool/thread_pool.h"

namespace kestrel::tools {
namespace {

struct Counts {
  std::vector<std::atomic<int32_t>> runs;
  std::mutex mutex;
  std::set<std::thread::id> threads;
  explicit Counts(size_t n) : runs(n) {}
};

void CountTask(void* context, int32_t index) {
  Counts& c = *static_cast<Counts*>(context);
  c.runs[size_t(index)].fetch_add(1);
  // Long enough that the other threads get to claim tasks too.
  const auto until = std::chrono::steady_clock::now() + std::chrono::microseconds(200);
  while (std::chrono::steady_clock::now() < until) {
  }
  std::lock_guard<std::mutex> lock(c.mutex);
  c.threads.insert(std::this_thread::get_id());
}

TEST(ThreadPoolTest, EveryTaskRunsOnce) {
  for (const int32_t threads : {1, 2, 3, 5}) {
    ThreadPool pool(threads);
    EXPECT_EQ(pool.thread_count(), threads);
    for (const int32_t count : {0, 1, 2, 7, 64}) {
      for (int repeat = 0; repeat < 20; ++repeat) {
        Counts c{static_cast<size_t>(count)};
        pool.ParallelFor(count, &CountTask, &c);
        for (int32_t i = 0; i < count; ++i) ASSERT_EQ(c.runs[size_t(i)].load(), 1) << threads << " " << count;
      }
    }
  }
}

TEST(ThreadPoolTest, UsesSeveralThreads) {
  ThreadPool pool(2);
  Counts c(400);
  pool.ParallelFor(400, &CountTask, &c);  // 80 ms of tasks: the worker wakes up and takes some
  EXPECT_EQ(c.threads.size(), 2u);
}

// The caller owns the first share of the indices and starts on it at once, so consecutive calls
// give it the same memory (kernels number their tasks by rows). The worker would have to run its
// whole share (32 tasks of 100 us) before it could take task 0.
void RecordThread(void* context, int32_t index) {
  auto& threads = *static_cast<std::vector<std::thread::id>*>(context);
  threads[size_t(index)] = std::this_thread::get_id();
  const auto until = std::chrono::steady_clock::now() + std::chrono::microseconds(100);
  while (std::chrono::steady_clock::now() < until) {
  }
}

TEST(ThreadPoolTest, CallerStartsOnTheFirstShare) {
  ThreadPool pool(2);
  for (int repeat = 0; repeat < 20; ++repeat) {
    std::vector<std::thread::id> threads(64);
    pool.ParallelFor(64, &RecordThread, &threads);
    ASSERT_EQ(threads[0], std::this_thread::get_id()) << repeat;
  }
}

TEST(ThreadPoolTest, RejectsNoThreads) { EXPECT_THROW(ThreadPool(0), std::invalid_argument); }

}  // namespace
}  // namespace kestrel::tools
