// Zero heap allocations while loading, planning and running 100 frames, counted by the firmware
// simulator's allocator replacement (firmware-sim/heap_counter.h), which this binary links.
#include <gtest/gtest.h>

#include <cstdlib>
#include <vector>

#include "firmware-sim/heap_counter.h"
#include "kestrel/memory_planner.h"
#include "kestrel/model.h"
#include "kestrel/session.h"
#include "model_test_support.h"

namespace kestrel {
namespace {

using model_file::RandomModelHead;

// The counter works: allocations that escape (so the compiler cannot elide them) are seen.
std::vector<int>* g_escaped = nullptr;
void* volatile g_escaped_block = nullptr;

TEST(NoHeap, CountingSeesAllocations) {
  fwsim::StartCountingAllocations();
  g_escaped = new std::vector<int>(100);
  g_escaped_block = std::malloc(10);
  fwsim::StopCountingAllocations();
  delete g_escaped;
  std::free(g_escaped_block);
  EXPECT_GE(fwsim::CountedAllocations(), 3);  // the vector, its storage, the malloc
}

TEST(NoHeap, LoadPlanAndHundredFrames) {
  for (const RandomModelHead head : {RandomModelHead::kLstm, RandomModelHead::kFullyConnected}) {
    for (const HeadMode mode : {HeadMode::kSlidingWindow, HeadMode::kCarriedState}) {
      // Everything the caller owns is made before counting starts.
      const std::vector<uint8_t> serialized = testing::SmallModel(head);
      const model_file::AlignedBytes bytes(serialized);
      const auto frames = testing::RandomFrames(100, 21);
      model_file::AlignedBytes scratch(1 << 16);
      model_file::AlignedBytes arena(1 << 20);
      SessionOptions options;
      options.head_mode = mode;
      Pose pose;
      Model model;
      Session session;

      fwsim::StartCountingAllocations();
      const Status loaded = model.Load(bytes.data(), bytes.size());
      MemoryReport report;
      const Status measured = Session::Measure(model, options, scratch.data(), scratch.size(), &report);
      const Status initialised = session.Init(model, options, arena.data(), report.arena_bytes);
      int pushed = 0;
      for (const auto& f : frames) pushed += session.Push(f.frame, &pose).ok() ? 1 : 0;
      session.Reset();
      fwsim::StopCountingAllocations();

      ASSERT_TRUE(loaded.ok()) << loaded.message();
      ASSERT_TRUE(measured.ok()) << measured.message();
      ASSERT_TRUE(initialised.ok()) << initialised.message();
      EXPECT_LE(report.arena_bytes, arena.size());
      EXPECT_EQ(pushed, 100);
      EXPECT_EQ(fwsim::CountedAllocations(), 0);
    }
  }
}

}  // namespace
}  // namespace kestrel
