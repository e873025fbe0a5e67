// The thread-safety contract (docs/integrating.md): a loaded Model is immutable and may serve
// several Sessions at the same time, each Session used by one thread at a time. Two sessions on
// one model, made and run at once on two threads (on every kernel table this CPU has), give
// exactly the poses each gives alone on one thread; a session whose pool runs parallel sections
// gives the one-thread poses.
#include <gtest/gtest.h>

#include <array>
#include <string>
#include <thread>
#include <vector>

#include "kestrel/kernels/select.h"
#include "kestrel/session.h"
#include "model_test_support.h"
#include "tools/host/thread_pool.h"

namespace kestrel {
namespace {

using model_file::RandomModelHead;
using RawPose = std::array<int32_t, 7>;

std::vector<RawPose> PushAll(Session& session, const std::vector<testing::TestFrame>& frames) {
  std::vector<RawPose> poses;
  for (const auto& frame : frames) {
    Pose pose;
    const Status status = session.Push(frame.frame, &pose);
    EXPECT_TRUE(status.ok()) << status.message();
    RawPose raw;
    std::copy(pose.raw, pose.raw + 7, raw.begin());
    poses.push_back(raw);
  }
  return poses;
}

// The kernel tables this build and CPU have.
std::vector<kernels::KernelChoice> AvailableChoices() {
  std::vector<kernels::KernelChoice> available;
  for (const kernels::KernelChoice choice :
       {kernels::KernelChoice::kReference, kernels::KernelChoice::kAvx2, kernels::KernelChoice::kAvx512Vnni,
        kernels::KernelChoice::kNeon, kernels::KernelChoice::kNeonDot}) {
    if (kernels::KernelChoiceAvailable(choice)) available.push_back(choice);
  }
  return available;
}

TEST(SessionThreads, TwoSessionsOnOneModelEqualOneThread) {
  const testing::LoadedModel loaded(testing::SmallModel(RandomModelHead::kLstm));
  // Different frames and head modes per session, so a session reading the other's memory shows.
  const auto frames_a = testing::RandomFrames(20, 1);
  const auto frames_b = testing::RandomFrames(20, 2);
  for (const kernels::KernelChoice choice : AvailableChoices()) {
    SCOPED_TRACE(kernels::KernelChoiceName(choice));
    SessionOptions options_a;
    options_a.kernels = choice;
    options_a.head_mode = HeadMode::kSlidingWindow;
    SessionOptions options_b = options_a;
    options_b.head_mode = HeadMode::kCarriedState;

    testing::TestSession alone_a(loaded.model, options_a);
    testing::TestSession alone_b(loaded.model, options_b);
    const std::vector<RawPose> expected_a = PushAll(alone_a.session, frames_a);
    const std::vector<RawPose> expected_b = PushAll(alone_b.session, frames_b);

    // Each thread makes its own session (Measure, Init) and runs it.
    std::vector<RawPose> got_a, got_b;
    std::thread thread_a([&] {
      testing::TestSession a(loaded.model, options_a);
      got_a = PushAll(a.session, frames_a);
    });
    std::thread thread_b([&] {
      testing::TestSession b(loaded.model, options_b);
      got_b = PushAll(b.session, frames_b);
    });
    thread_a.join();
    thread_b.join();
    EXPECT_EQ(got_a, expected_a);
    EXPECT_EQ(got_b, expected_b);
  }
}

// Parallel sections (memory_planner.h) run an inception block's branches on the pool's threads
// at once: on every table, a GoogLeNet at width 0.25 gives the one-thread poses with 2 and 3
// threads, sections on or off.
TEST(SessionThreads, ParallelSectionsGiveTheOneThreadPoses) {
  model_file::RandomModelOptions generate;
  generate.arch = model_file::RandomModelArch::kGoogLeNet;
  generate.input_size = 64;
  generate.width = 0.25;
  generate.progress = false;
  const testing::LoadedModel loaded(model_file::GenerateRandomModel(generate));
  const auto frames = testing::RandomFrames(4, 3);
  host::ThreadPool two(2), three(3);
  for (const kernels::KernelChoice choice : AvailableChoices()) {
    SCOPED_TRACE(kernels::KernelChoiceName(choice));
    SessionOptions options;
    options.kernels = choice;
    testing::TestSession alone(loaded.model, options);
    const std::vector<RawPose> expected = PushAll(alone.session, frames);
    for (WorkerPool* pool : {static_cast<WorkerPool*>(&two), static_cast<WorkerPool*>(&three)}) {
      for (const bool sections : {true, false}) {
        SCOPED_TRACE(std::to_string(pool->thread_count()) + " threads, sections " + (sections ? "on" : "off"));
        options.workers = pool;
        options.parallel_sections = sections;
        testing::TestSession threaded(loaded.model, options);
        const int32_t planned = threaded.session.plan().report().parallel_sections;
        if (sections) {
          EXPECT_GT(planned, 4);
        } else {
          EXPECT_EQ(planned, 0);
        }
        EXPECT_EQ(PushAll(threaded.session, frames), expected);
      }
    }
  }
}

}  // namespace
}  // namespace kestrel
