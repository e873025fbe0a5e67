// Zero heap allocations while loading, planning and running 100 frames.
//
// This binary replaces malloc, calloc, realloc, free and the aligned allocators (forwarding to
// glibc's __libc_* entry points) and operator new/delete (through malloc), and counts every
// allocation made while `g_counting` is set. Under AddressSanitizer, which owns the allocator,
// the same counting goes through its malloc hook instead.
#include <gtest/gtest.h>

#include <atomic>
#include <cstdlib>
#include <new>
#include <vector>

#include "kestrel/memory_planner.h"
#include "kestrel/model.h"
#include "kestrel/session.h"
#include "model_test_support.h"

namespace {
std::atomic<bool> g_counting{false};
std::atomic<long> g_allocations{0};
void CountAllocation() {
  if (g_counting.load(std::memory_order_relaxed)) g_allocations.fetch_add(1, std::memory_order_relaxed);
}
}  // namespace

#if defined(__SANITIZE_ADDRESS__)
// From <sanitizer/allocator_interface.h> (not installed with every compiler).
extern "C" int __sanitizer_install_malloc_and_free_hooks(void (*malloc_hook)(const volatile void*, size_t),
                                                         void (*free_hook)(const volatile void*));
namespace {
void OnMalloc(const volatile void*, size_t) { CountAllocation(); }
void OnFree(const volatile void*) {}
const int kHooksInstalled = __sanitizer_install_malloc_and_free_hooks(OnMalloc, OnFree);
}  // namespace
#else
extern "C" {
void* __libc_malloc(size_t size);
void* __libc_calloc(size_t count, size_t size);
void* __libc_realloc(void* p, size_t size);
void* __libc_memalign(size_t alignment, size_t size);
void __libc_free(void* p);

void* malloc(size_t size) {
  CountAllocation();
  return __libc_malloc(size);
}
void* calloc(size_t count, size_t size) {
  CountAllocation();
  return __libc_calloc(count, size);
}
void* realloc(void* p, size_t size) {
  CountAllocation();
  return __libc_realloc(p, size);
}
void* memalign(size_t alignment, size_t size) {
  CountAllocation();
  return __libc_memalign(alignment, size);
}
void* aligned_alloc(size_t alignment, size_t size) {
  CountAllocation();
  return __libc_memalign(alignment, size);
}
int posix_memalign(void** out, size_t alignment, size_t size) {
  CountAllocation();
  *out = __libc_memalign(alignment, size);
  return *out == nullptr ? 12 /* ENOMEM */ : 0;
}
void free(void* p) { __libc_free(p); }
}  // extern "C"

void* operator new(size_t size) {
  void* p = std::malloc(size == 0 ? 1 : size);
  if (p == nullptr) throw std::bad_alloc();
  return p;
}
void* operator new[](size_t size) { return operator new(size); }
void* operator new(size_t size, const std::nothrow_t&) noexcept { return std::malloc(size == 0 ? 1 : size); }
void* operator new[](size_t size, const std::nothrow_t&) noexcept { return std::malloc(size == 0 ? 1 : size); }
void operator delete(void* p) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete(void* p, size_t) noexcept { std::free(p); }
void operator delete[](void* p, size_t) noexcept { std::free(p); }
#endif

namespace kestrel {
namespace {

using exporter::TestHead;

// The counter works: allocations that escape (so the compiler cannot elide them) are seen.
std::vector<int>* g_escaped = nullptr;
void* volatile g_escaped_block = nullptr;

TEST(NoHeap, CountingSeesAllocations) {
  g_allocations = 0;
  g_counting = true;
  g_escaped = new std::vector<int>(100);
  g_escaped_block = std::malloc(10);
  g_counting = false;
  delete g_escaped;
  std::free(g_escaped_block);
  EXPECT_GE(g_allocations.load(), 3);  // the vector, its storage, the malloc
}

TEST(NoHeap, LoadPlanAndHundredFrames) {
  for (const TestHead head : {TestHead::kLstm, TestHead::kFullyConnected}) {
    for (const HeadMode mode : {HeadMode::kSlidingWindow, HeadMode::kCarriedState}) {
      // Everything the caller owns is made before counting starts.
      const std::vector<uint8_t> serialized = testing::SmallModel(head);
      const exporter::AlignedBytes bytes(serialized);
      const auto frames = testing::RandomFrames(100, 21);
      exporter::AlignedBytes scratch(1 << 16);
      exporter::AlignedBytes arena(1 << 20);
      SessionOptions options;
      options.head_mode = mode;
      Pose pose;
      Model model;
      Session session;

      g_allocations = 0;
      g_counting = true;
      const Status loaded = model.Load(bytes.data(), bytes.size());
      MemoryReport report;
      const Status measured = Session::Measure(model, options, scratch.data(), scratch.size(), &report);
      const Status initialised = session.Init(model, options, arena.data(), report.arena_bytes);
      int pushed = 0;
      for (const auto& f : frames) pushed += session.Push(f.frame, &pose).ok() ? 1 : 0;
      session.Reset();
      g_counting = false;

      ASSERT_TRUE(loaded.ok()) << loaded.message();
      ASSERT_TRUE(measured.ok()) << measured.message();
      ASSERT_TRUE(initialised.ok()) << initialised.message();
      EXPECT_LE(report.arena_bytes, arena.size());
      EXPECT_EQ(pushed, 100);
      EXPECT_EQ(g_allocations.load(), 0);
    }
  }
}

}  // namespace
}  // namespace kestrel
