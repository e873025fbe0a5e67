// The simulator's parts: deadline accounting, pose checks and errors, the heap counter, the
// stack meter and the fault injector.
#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "firmware-sim/deadline.h"
#include "firmware-sim/fault_injector.h"
#include "firmware-sim/heap_counter.h"
#include "firmware-sim/pose_check.h"
#include "firmware-sim/stack_meter.h"
#include "fw_sim_test_support.h"
#include "kestrel/memory_planner.h"
#include "kestrel/model.h"
#include "kestrel/schema/kestrel_model_generated.h"
#include "kestrel/session.h"
#include "trainer/model_file/model_file.h"

namespace kestrel::fwsim {
namespace {

TEST(DeadlineAccount, CountsAsDefined) {
  // Period 100 us, arrivals every 100 us. By hand (docs/firmware-sim.md):
  //   frame  compute  start  finish  response  miss  overrun  late start
  //     0      50       0      50       50
  //     1     150     100     250      150      x      x
  //     2      50     250     300      100                       x
  //     3      50     300     350       50
  //     4     250     400     650      250      x      x
  //     5      10     650     660      160      x                x
  DeadlineAccount account(100);
  const double computes[] = {50, 150, 50, 50, 250, 10};
  const double starts[] = {0, 100, 250, 300, 400, 650};
  const bool misses[] = {false, true, false, false, true, true};
  const bool late[] = {false, false, true, false, false, true};
  for (int i = 0; i < 6; ++i) {
    const FrameTiming t = account.Schedule(100.0 * i, computes[i]);
    EXPECT_EQ(t.start_us, starts[i]) << i;
    EXPECT_EQ(t.finish_us, starts[i] + computes[i]) << i;
    EXPECT_EQ(t.deadline_miss, misses[i]) << i;
    EXPECT_EQ(t.late_start, late[i]) << i;
    EXPECT_EQ(t.overrun, computes[i] > 100) << i;
  }
  EXPECT_EQ(account.frames(), 6);
  EXPECT_EQ(account.deadline_misses(), 3);
  EXPECT_EQ(account.overruns(), 2);
  EXPECT_EQ(account.late_starts(), 2);
  EXPECT_EQ(account.max_start_delay_us(), 150);  // frame 5: 650 - 500
}

TEST(DeadlineAccount, RecordedTimesUseTheSameDefinition) {
  DeadlineAccount account(1000);
  // Wakes 30 us late (not a late start: nothing was running), then a frame that overran.
  FrameTiming t = account.Record(0, 30, 1500);
  EXPECT_FALSE(t.late_start);
  EXPECT_TRUE(t.deadline_miss);
  EXPECT_TRUE(t.overrun);
  t = account.Record(1000, 1500, 1600);
  EXPECT_TRUE(t.late_start);
  EXPECT_FALSE(t.deadline_miss);
  EXPECT_EQ(t.compute_us, 100);
  EXPECT_EQ(account.max_start_delay_us(), 500);
}

TEST(PoseCheck, Errors) {
  const float c[3] = {3, 4, 0};
  const double origin[3] = {0, 0, 0};
  EXPECT_DOUBLE_EQ(PositionError(c, origin), 5);
  const float identity[4] = {1, 0, 0, 0};
  const double minus_identity[4] = {-1, 0, 0, 0};
  EXPECT_NEAR(OrientationErrorDeg(identity, minus_identity), 0, 1e-6);       // q and -q: one rotation
  const double about_z[4] = {std::cos(M_PI / 4), 0, 0, std::sin(M_PI / 4)};  // 90 degrees
  EXPECT_NEAR(OrientationErrorDeg(identity, about_z), 90, 1e-4);
  const float unnormalised[4] = {2, 0, 0, 0};
  EXPECT_NEAR(OrientationErrorDeg(unnormalised, about_z), 90, 1e-4);
}

TEST(PoseCheck, Validity) {
  Pose pose = {{1, 2, 3}, {1, 0, 0, 0}, {}};
  EXPECT_TRUE(IsValidPose(pose));
  pose.orientation[0] = 1 + 2e-5f;
  EXPECT_FALSE(IsValidPose(pose));
  pose.orientation[0] = 1;
  pose.position[1] = std::nanf("");
  EXPECT_FALSE(IsValidPose(pose));
  pose.position[1] = 0;
  pose.orientation[0] = -1;
  EXPECT_FALSE(IsValidPose(pose));  // w >= 0 is the runtime's convention
  pose.orientation[0] = std::nanf("");
  EXPECT_FALSE(IsValidPose(pose));
  pose.orientation[0] = INFINITY;
  EXPECT_FALSE(IsValidPose(pose));
}

TEST(PoseCheck, MedianAndPercentile) {
  std::vector<double> v = {5, 1, 4, 2, 3};
  EXPECT_EQ(Median(v.data(), v.size()), 3);
  v = {4, 1, 3, 2};
  EXPECT_EQ(Median(v.data(), v.size()), 2.5);
  std::vector<double> hundred;
  for (int i = 100; i >= 1; --i) hundred.push_back(i);
  EXPECT_EQ(Percentile(hundred.data(), hundred.size(), 99), 99);  // rank ceil(0.99 * 100) = 99
  EXPECT_EQ(Percentile(hundred.data(), hundred.size(), 50), 50);
  EXPECT_EQ(Percentile(hundred.data(), hundred.size(), 100), 100);
  EXPECT_EQ(Percentile(hundred.data(), 1, 99), hundred[0]);
  EXPECT_EQ(Median(nullptr, 0), 0);
}

// The allocator replacement that kestrel-fw-sim links is the one linked here: it must see
// allocations that escape.
std::vector<int>* g_escaped = nullptr;
TEST(HeapCounter, SeesAllocations) {
  StartCountingAllocations();
  g_escaped = new std::vector<int>(100);
  void* volatile block = std::malloc(10);
  StopCountingAllocations();
  EXPECT_GE(CountedAllocations(), 3);
  delete g_escaped;
  std::free(block);
  StartCountingAllocations();
  StopCountingAllocations();
  EXPECT_EQ(CountedAllocations(), 0);
}

__attribute__((noinline)) int UseStack(int bytes) {
  volatile unsigned char area[16384];
  for (int i = 0; i < bytes; ++i) area[i] = static_cast<unsigned char>(i);
  return area[bytes / 2];
}

TEST(StackMeter, MeasuresWhatACallUses) {
  if (!StackMeter::Available()) GTEST_SKIP() << "not measurable under AddressSanitizer";
  StackMeter::Paint();
  UseStack(16384);
  const size_t used = StackMeter::Used();
  // The 16 KiB array plus UseStack's frame, counted from just below the caller's stack
  // pointer: 16384 bytes within a few tens.
  EXPECT_GE(used, 16384u - 64);
  EXPECT_LT(used, 16384u + 512);
  StackMeter::Paint();
  const size_t nothing = StackMeter::Used();
  EXPECT_LT(nothing, 256u);
}

struct LoadedTiny {
  model_file::AlignedBytes bytes;
  Model model;
  explicit LoadedTiny(model_file::RandomModelHead head) {
    model_file::RandomModelOptions options;
    options.arch = model_file::RandomModelArch::kTiny;
    options.head = head;
    options.input_size = 16;
    options.width = 0.5;
    options.lstm_units = 4;
    options.fc_units = 8;
    options.sequence_length = 3;
    options.progress = false;
    bytes = model_file::AlignedBytes(model_file::GenerateRandomModel(options));
    EXPECT_TRUE(model.Load(bytes.data(), bytes.size()).ok());
  }
};

TEST(FaultInjector, WeightFlipsLandInWeightsAndAreCaught) {
  LoadedTiny tiny(model_file::RandomModelHead::kLstm);
  FaultInjector injector(FaultKind::kBitflipWeights, 1, 9);
  for (int trial = 0; trial < 50; ++trial) {
    const BitLocation bit = injector.FlipWeightBit(tiny.model, tiny.bytes.data());
    bool in_buffer = false;
    for (const fb::Buffer* buffer : *tiny.model.fb().buffers()) {
      if (buffer->data() == nullptr) continue;
      const uint64_t begin = static_cast<uint64_t>(buffer->data()->data() - tiny.bytes.data());
      in_buffer = in_buffer || (bit.byte >= begin && bit.byte < begin + buffer->data()->size());
    }
    EXPECT_TRUE(in_buffer) << bit.byte;
    EXPECT_EQ(tiny.model.Reverify().code(), StatusCode::kCorruptWeights);
    tiny.bytes.data()[bit.byte] ^= static_cast<uint8_t>(1u << bit.bit);
    EXPECT_TRUE(tiny.model.Reverify().ok());
  }
}

TEST(FaultInjector, DamagedFramesAreRejectedByPreprocessing) {
  std::vector<uint8_t> pixels(64 * 48 * 3);
  FaultInjector injector(FaultKind::kTruncateFrame, 1, 3);
  InputTransform transform;
  transform.width = transform.height = 16;
  std::vector<int8_t> out(16 * 16 * 3);
  int kinds[2] = {0, 0};
  for (int trial = 0; trial < 200; ++trial) {
    Frame frame;
    frame.pixels = pixels.data();
    frame.size_bytes = pixels.size();
    frame.width = 64;
    frame.height = 48;
    frame.stride_bytes = 64 * 3;
    ASSERT_TRUE(Preprocess(frame, transform, CropOffset(), out.data(), out.size()).ok());
    const std::string kind = injector.DamageFrame(&frame);
    ++kinds[kind == "truncated-frame" ? 0 : 1];
    EXPECT_FALSE(Preprocess(frame, transform, CropOffset(), out.data(), out.size()).ok()) << kind;
  }
  EXPECT_GT(kinds[0], 50);
  EXPECT_GT(kinds[1], 50);
}

TEST(FaultInjector, StaleStateCoversStateAndWindow) {
  LoadedTiny tiny(model_file::RandomModelHead::kLstm);
  for (const HeadMode mode : {HeadMode::kSlidingWindow, HeadMode::kCarriedState}) {
    SessionOptions options;
    options.head_mode = mode;
    model_file::AlignedBytes scratch(MemoryPlan::BookkeepingBytes(tiny.model));
    MemoryReport need;
    ASSERT_TRUE(Session::Measure(tiny.model, options, scratch.data(), scratch.size(), &need).ok());
    model_file::AlignedBytes arena(need.arena_bytes);
    Session session;
    ASSERT_TRUE(session.Init(tiny.model, options, arena.data(), arena.size()).ok());
    FaultInjector injector(FaultKind::kStaleState, 1, 4);
    size_t state_bytes = 0;
    for (int32_t i = 0; i < tiny.model.tensor_count(); ++i) {
      if (tiny.model.tensor(i).is_state()) state_bytes += TensorBytes(tiny.model.tensor(i));
    }
    const size_t window_bytes =
        mode == HeadMode::kSlidingWindow ? 3 * TensorBytes(tiny.model.tensor(tiny.model.feature_tensor())) : 0;
    EXPECT_GT(state_bytes, 0u);
    EXPECT_EQ(injector.CorruptState(tiny.model, session), state_bytes + window_bytes);
  }
}

TEST(FaultInjector, RateAndKinds) {
  FaultInjector injector(FaultKind::kDropFrame, 0.25, 11);
  int strikes = 0;
  for (int i = 0; i < 10000; ++i) strikes += injector.Strikes() ? 1 : 0;
  EXPECT_NEAR(strikes, 2500, 200);
  FaultInjector never(FaultKind::kDropFrame, 0, 11);
  for (int i = 0; i < 1000; ++i) EXPECT_FALSE(never.Strikes());
  FaultKind kind;
  ASSERT_TRUE(ParseFaultKind("stale-state", &kind));
  EXPECT_EQ(kind, FaultKind::kStaleState);
  EXPECT_STREQ(FaultKindName(FaultKind::kBitflipWeights), "bitflip-weights");
  EXPECT_FALSE(ParseFaultKind("bitflip", &kind));
}

}  // namespace
}  // namespace kestrel::fwsim
