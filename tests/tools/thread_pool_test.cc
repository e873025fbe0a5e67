// The host WorkerPool: every task runs exactly once per ParallelFor, on several threads when the
// pool has them, for any count, many calls in a row.
#include <gtest/gtest.h>
#include <sys/resource.h>
#include <unistd.h>

#include <cstdlib>

#include <atomic>
#include <chrono>
#include <cstdint>
#include <map>
#include <mutex>
#include <set>
#include <stdexcept>
#include <thread>
#include <vector>

#include "tools/host/thread_pool.h"

namespace kestrel::host {
namespace {

struct Counts {
  std::vector<std::atomic<int32_t>> runs;
  std::mutex mutex;
  std::set<std::thread::id> threads;
  // Per thread number: tasks running with it now (must never exceed 1), and the OS thread that
  // had it (one number is always the same thread).
  std::atomic<int32_t> busy[8] = {};
  std::atomic<int32_t> thread_out_of_range{0};
  std::atomic<int32_t> number_shared{0};
  std::map<int32_t, std::thread::id> owner;
  explicit Counts(size_t n) : runs(n) {}
};

void CountTask(void* context, int32_t index, int32_t thread) {
  Counts& c = *static_cast<Counts*>(context);
  c.runs[size_t(index)].fetch_add(1);
  if (thread < 0 || thread >= 8) {
    c.thread_out_of_range.fetch_add(1);
    return;
  }
  if (c.busy[thread].fetch_add(1) != 0) c.number_shared.fetch_add(1);
  // Long enough that the other threads get to claim tasks too.
  const auto until = std::chrono::steady_clock::now() + std::chrono::microseconds(200);
  while (std::chrono::steady_clock::now() < until) {
  }
  c.busy[thread].fetch_sub(1);
  std::lock_guard<std::mutex> lock(c.mutex);
  c.threads.insert(std::this_thread::get_id());
  const auto [it, inserted] = c.owner.emplace(thread, std::this_thread::get_id());
  if (!inserted && it->second != std::this_thread::get_id()) c.number_shared.fetch_add(1);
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
        // The thread numbers the tasks were given: inside [0, thread_count()), one OS thread each.
        ASSERT_EQ(c.thread_out_of_range.load(), 0) << threads << " " << count;
        ASSERT_EQ(c.number_shared.load(), 0) << threads << " " << count;
        for (const auto& [number, id] : c.owner) ASSERT_LT(number, threads);
      }
    }
  }
}

// Thousands of jobs of instant tasks back to back: workers still finishing one job while the
// next is published must neither take a task of the new job with the old one's context nor lose
// one (which would hang ParallelFor).
void CountOnly(void* context, int32_t index, int32_t) {
  static_cast<std::vector<std::atomic<int32_t>>*>(context)->at(size_t(index)).fetch_add(1);
}

TEST(ThreadPoolTest, ManyShortJobsInARow) {
  for (const int32_t threads : {2, 3, 4}) {
    ThreadPool pool(threads);
    for (int job = 0; job < 20000; ++job) {
      const int32_t count = 2 + job % 19;
      std::vector<std::atomic<int32_t>> runs(static_cast<size_t>(count));
      pool.ParallelFor(count, &CountOnly, &runs);
      for (int32_t i = 0; i < count; ++i) ASSERT_EQ(runs[size_t(i)].load(), 1) << threads << " job " << job;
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
// give it the same memory (kernels number their tasks by rows). The workers' tasks wait until the
// caller has begun, so a worker can never finish its own share and take task 0 first.
struct FirstShare {
  std::thread::id caller = std::this_thread::get_id();
  std::atomic<bool> caller_began{false};
  std::atomic<int32_t> caller_first{-1};
};

void RecordFirstShare(void* context, int32_t index, int32_t) {
  auto& c = *static_cast<FirstShare*>(context);
  if (std::this_thread::get_id() == c.caller) {
    int32_t none = -1;
    c.caller_first.compare_exchange_strong(none, index);
    c.caller_began.store(true);
  } else {
    while (!c.caller_began.load()) std::this_thread::yield();
  }
}

TEST(ThreadPoolTest, CallerStartsOnTheFirstShare) {
  for (const int32_t threads : {2, 3}) {
    ThreadPool pool(threads);
    for (int repeat = 0; repeat < 50; ++repeat) {
      FirstShare c;
      pool.ParallelFor(12, &RecordFirstShare, &c);
      ASSERT_EQ(c.caller_first.load(), 0) << threads << " threads, repeat " << repeat;
    }
  }
}

TEST(ThreadPoolTest, RejectsNoThreads) { EXPECT_THROW(ThreadPool(0), std::invalid_argument); }

// Under a 256 MB address space (8 MB stacks), asks for 1000 threads; exits 0 when that is the
// error it should be.
[[noreturn]] void StartTooManyThreads() {
  ::alarm(20);  // a hang ends the child (and fails the test) instead of the run
  rlimit limit;
  limit.rlim_cur = limit.rlim_max = rlim_t{256} << 20;
  ::setrlimit(RLIMIT_AS, &limit);
  try {
    ThreadPool pool(1000);
  } catch (const std::runtime_error& e) {
    std::exit(std::string(e.what()).find("ThreadPool: the system refused thread ") == 0 ? 0 : 2);
  }
  std::exit(3);  // all 1000 started: the limit did not bite
}

// A thread the system refuses is an error once the started threads are joined. It used to hang
// for ever in the condition variable's destructor, which the waiting workers held (kestrel run
// --threads 256 under ulimit -v 2000000).
TEST(ThreadPoolTest, AThreadTheSystemRefusesIsAnErrorNotAHang) {
  EXPECT_EXIT(StartTooManyThreads(), ::testing::ExitedWithCode(0), "");
}

}  // namespace
}  // namespace kestrel::host
