// The thread-safety contract (docs/integrating.md): a loaded Model is immutable and may serve
// several Sessions at the same time, each Session used by one thread at a time. Two sessions on
// one model, made and run at once on two threads (on every kernel table this CPU has), give
// exactly the poses each gives alone on one thread.
#include <gtest/gtest.h>

#include <array>
#include <thread>
#include <vector>

#include "kestrel/kernels/select.h"
#include "kestrel/session.h"
#include "model_test_support.h"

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

TEST(SessionThreads, TwoSessionsOnOneModelEqualOneThread) {
  const testing::LoadedModel loaded(testing::SmallModel(RandomModelHead::kLstm));
  // Different frames and head modes per session, so a session reading the other's memory shows.
  const auto frames_a = testing::RandomFrames(20, 1);
  const auto frames_b = testing::RandomFrames(20, 2);
  for (const kernels::KernelChoice choice :
       {kernels::KernelChoice::kReference, kernels::KernelChoice::kAvx2, kernels::KernelChoice::kAvx512Vnni,
        kernels::KernelChoice::kNeon, kernels::KernelChoice::kNeonDot}) {
    if (!kernels::KernelChoiceAvailable(choice)) continue;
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

}  // namespace
}  // namespace kestrel
