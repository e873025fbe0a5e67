// Sessions: the sliding window equals a from-scratch recomputation of the window, carried state
// equals an unfilled window, Reset restores the start, and the pose is well formed.
#include "kestrel/session.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <vector>

#include "kestrel/kernels/reference.h"
#include "kestrel/schema/kestrel_model_generated.h"
#include "model_test_support.h"

namespace kestrel {
namespace {

using model_file::RandomModelHead;
using testing::LoadedModel;
using testing::RandomFrames;
using testing::SmallModel;
using testing::TestSession;

using RawPose = std::array<int32_t, 7>;

SessionOptions Options(HeadMode mode, int32_t window = 0) {
  SessionOptions options;
  options.head_mode = mode;
  options.window_length = window;
  return options;
}

RawPose PushFrame(Session& session, const Frame& frame) {
  Pose pose;
  const Status status = session.Push(frame, &pose);
  EXPECT_TRUE(status.ok()) << status.message();
  RawPose raw;
  std::copy(pose.raw, pose.raw + 7, raw.begin());
  return raw;
}

TEST(Session, SlidingWindowEqualsRecomputingTheWindow) {
  const LoadedModel loaded(SmallModel(RandomModelHead::kLstm));
  const auto frames = RandomFrames(9, 11);
  constexpr int kWindow = 3;
  TestSession sliding(loaded.model, Options(HeadMode::kSlidingWindow, kWindow));
  TestSession scratch(loaded.model, Options(HeadMode::kCarriedState));
  for (size_t k = 0; k < frames.size(); ++k) {
    const RawPose windowed = PushFrame(sliding.session, frames[k].frame);
    EXPECT_EQ(sliding.session.frames_in_window(), std::min<int>(int(k) + 1, kWindow));
    // From scratch: state zeroed, the CNN and the cells run on every frame of the window.
    scratch.session.Reset();
    RawPose recomputed{};
    for (size_t j = k + 1 - std::min<size_t>(k + 1, kWindow); j <= k; ++j) {
      recomputed = PushFrame(scratch.session, frames[j].frame);
    }
    EXPECT_EQ(windowed, recomputed) << "frame " << k;
  }
}

TEST(Session, CarriedStateEqualsAWindowThatIsNotFullYet) {
  const LoadedModel loaded(SmallModel(RandomModelHead::kLstm));
  const auto frames = RandomFrames(6, 12);
  TestSession carried(loaded.model, Options(HeadMode::kCarriedState));
  TestSession window(loaded.model, Options(HeadMode::kSlidingWindow, 16));
  std::vector<RawPose> poses;
  for (const auto& f : frames) {
    const RawPose a = PushFrame(carried.session, f.frame);
    EXPECT_EQ(a, PushFrame(window.session, f.frame));
    poses.push_back(a);
  }
  // The state is carried: the same frame again gives another pose.
  EXPECT_NE(PushFrame(carried.session, frames.back().frame), poses.back());
}

TEST(Session, ResetRestartsTheStream) {
  const LoadedModel loaded(SmallModel(RandomModelHead::kLstm));
  const auto frames = RandomFrames(5, 13);
  for (const HeadMode mode : {HeadMode::kCarriedState, HeadMode::kSlidingWindow}) {
    TestSession t(loaded.model, Options(mode, 2));
    std::vector<RawPose> first, second;
    for (const auto& f : frames) first.push_back(PushFrame(t.session, f.frame));
    t.session.Reset();
    EXPECT_EQ(t.session.frames_in_window(), 0);
    for (const auto& f : frames) second.push_back(PushFrame(t.session, f.frame));
    EXPECT_EQ(first, second);
  }
}

TEST(Session, PosesCarryTheTimestampAndTheResetCounter) {
  const LoadedModel loaded(SmallModel(RandomModelHead::kLstm));
  TestSession t(loaded.model, SessionOptions());
  const auto frames = testing::RandomFrames(4, 3);
  Pose pose;
  ASSERT_TRUE(t.session.Push(frames[0].frame, 1'700'000'000'123'456, &pose).ok());
  EXPECT_EQ(pose.timestamp_us, 1'700'000'000'123'456);
  EXPECT_EQ(pose.reset_counter, 0u);
  t.session.Reset();
  t.session.Reset();
  EXPECT_EQ(t.session.reset_counter(), 2u);
  ASSERT_TRUE(t.session.PushInput(std::vector<int8_t>(16 * 16 * 3).data(), 16 * 16 * 3, 42, &pose).ok());
  EXPECT_EQ(pose.timestamp_us, 42);
  EXPECT_EQ(pose.reset_counter, 2u);
  ASSERT_TRUE(t.session.Push(frames[1].frame, &pose).ok());  // no timestamp given
  EXPECT_EQ(pose.timestamp_us, 0);
  // Init starts the count again.
  ASSERT_TRUE(t.session.Init(loaded.model, SessionOptions(), t.arena.data(), t.arena.size()).ok());
  ASSERT_TRUE(t.session.Push(frames[2].frame, 7, &pose).ok());
  EXPECT_EQ(pose.reset_counter, 0u);
}

TEST(Session, PosesCarryTheModelsCovarianceOrMarkItUnknown) {
  const std::vector<uint8_t> plain = SmallModel(RandomModelHead::kFullyConnected);
  const auto frames = testing::RandomFrames(1, 4);
  {
    const LoadedModel old_file(plain);  // no PoseCovariance: what every earlier export wrote
    EXPECT_FALSE(old_file.model.pose_variances().known);
    TestSession t(old_file.model, SessionOptions());
    Pose pose;
    ASSERT_TRUE(t.session.Push(frames[0].frame, 5, &pose).ok());
    EXPECT_FALSE(pose.covariance_known);
    EXPECT_EQ(pose.position_variance[0], 0.0f);
  }
  const PoseVariances v = testing::TestVariances();
  const LoadedModel with(testing::WithPoseCovariance(plain, v));
  const PoseVariances read = with.model.pose_variances();
  EXPECT_TRUE(read.known);
  EXPECT_EQ(read.held_out_frames, 120);
  TestSession t(with.model, SessionOptions());
  Pose pose;
  ASSERT_TRUE(t.session.Push(frames[0].frame, 5, &pose).ok());
  EXPECT_TRUE(pose.covariance_known);
  for (int i = 0; i < 3; ++i) {
    EXPECT_EQ(pose.position_variance[i], v.position[i]);
    EXPECT_EQ(pose.orientation_variance[i], v.orientation[i]);
  }
  // The covariance changes nothing else.
  const LoadedModel loaded_plain(plain);
  TestSession u(loaded_plain.model, SessionOptions());
  Pose other;
  ASSERT_TRUE(u.session.Push(frames[0].frame, 5, &other).ok());
  EXPECT_TRUE(std::equal(pose.raw, pose.raw + 7, other.raw));
}

TEST(Session, FullyConnectedHeadIsStateless) {
  const LoadedModel loaded(SmallModel(RandomModelHead::kFullyConnected));
  const auto frames = RandomFrames(3, 14);
  TestSession carried(loaded.model, Options(HeadMode::kCarriedState));
  TestSession window(loaded.model, Options(HeadMode::kSlidingWindow));
  EXPECT_EQ(window.session.window_length(), 0);  // no ring for a head without cells
  const RawPose first = PushFrame(carried.session, frames[0].frame);
  PushFrame(carried.session, frames[1].frame);
  EXPECT_EQ(PushFrame(carried.session, frames[0].frame), first);
  EXPECT_EQ(PushFrame(window.session, frames[0].frame), first);
}

TEST(Session, PoseIsWellFormed) {
  const LoadedModel loaded(SmallModel(RandomModelHead::kLstm));
  TestSession t(loaded.model, SessionOptions());
  EXPECT_EQ(t.session.window_length(), loaded.model.fb().sequence_length());
  for (const auto& f : RandomFrames(4, 15)) {
    Pose pose;
    ASSERT_TRUE(t.session.Push(f.frame, &pose).ok());
    double norm = 0;
    for (int i = 0; i < 4; ++i) {
      EXPECT_FLOAT_EQ(pose.orientation[i], float(pose.raw[3 + i]) / float(1 << kernels::kQuaternionFractionBits));
      norm += double(pose.orientation[i]) * pose.orientation[i];
    }
    EXPECT_NEAR(std::sqrt(norm), 1.0, 1e-6);
    EXPECT_GE(pose.orientation[0], 0.0f);
    for (int i = 0; i < 3; ++i) {
      EXPECT_FLOAT_EQ(pose.position[i], float(pose.raw[i]) / float(1 << kernels::kPositionFractionBits));
    }
  }
}

TEST(Session, PushInputEqualsPushOfThePreprocessedFrame) {
  const LoadedModel loaded(SmallModel(RandomModelHead::kLstm));
  const auto frames = RandomFrames(1, 16);
  TestSession a(loaded.model, SessionOptions());
  TestSession b(loaded.model, SessionOptions());
  const RawPose expected = PushFrame(a.session, frames[0].frame);
  std::vector<int8_t> tensor(TensorBytes(loaded.model.tensor(loaded.model.input_tensor())));
  ASSERT_TRUE(
      Preprocess(frames[0].frame, ModelInputTransform(loaded.model), CropOffset(), tensor.data(), tensor.size()).ok());
  Pose pose;
  ASSERT_TRUE(b.session.PushInput(tensor.data(), tensor.size(), &pose).ok());
  EXPECT_TRUE(std::equal(expected.begin(), expected.end(), pose.raw));
  EXPECT_EQ(b.session.PushInput(tensor.data(), tensor.size() - 1, &pose).code(), StatusCode::kInvalidArgument);
}

// A format-2 model with the area rule: Push preprocesses with it (40x30 frames into 16x16 reduce the
// columns by 2.5, so they are box-averaged, and the rows by 1.9, so they stay bilinear).
TEST(Session, PushUsesTheModelsResampleRule) {
  model_file::RandomModelOptions options = testing::SmallModelOptions(RandomModelHead::kLstm);
  options.resample = ResampleFilter::kAreaWhenReducing;
  const LoadedModel loaded(model_file::GenerateRandomModel(options));
  const auto frames = RandomFrames(1, 17);
  TestSession a(loaded.model, SessionOptions());
  TestSession b(loaded.model, SessionOptions());
  const RawPose expected = PushFrame(a.session, frames[0].frame);
  InputTransform transform = ModelInputTransform(loaded.model);
  ASSERT_EQ(transform.resample, ResampleFilter::kAreaWhenReducing);
  std::vector<int8_t> area(TensorBytes(loaded.model.tensor(loaded.model.input_tensor()))), bilinear(area.size());
  ASSERT_TRUE(Preprocess(frames[0].frame, transform, CropOffset(), area.data(), area.size()).ok());
  Pose pose;
  ASSERT_TRUE(b.session.PushInput(area.data(), area.size(), &pose).ok());
  EXPECT_TRUE(std::equal(expected.begin(), expected.end(), pose.raw));
  transform.resample = ResampleFilter::kBilinear;
  ASSERT_TRUE(Preprocess(frames[0].frame, transform, CropOffset(), bilinear.data(), bilinear.size()).ok());
  EXPECT_NE(area, bilinear);
}

TEST(Session, ObserverSeesEveryOperator) {
  const LoadedModel loaded(SmallModel(RandomModelHead::kLstm));
  TestSession t(loaded.model, Options(HeadMode::kCarriedState));
  struct Seen {
    const Model* model;
    int calls[kStageCount] = {};
    bool outputs_match = true;
  } seen{&loaded.model};
  OperatorObserver observer;
  observer.context = &seen;
  observer.after_operator = [](void* context, Stage stage, int32_t index, int32_t output, const void* data,
                               int32_t pixel_stride) {
    auto* s = static_cast<Seen*>(context);
    ++s->calls[static_cast<int>(stage)];
    s->outputs_match = s->outputs_match && data != nullptr && pixel_stride > 0 &&
                       s->model->op(stage, index).outputs()->Get(0) == output;
  };
  t.session.set_observer(observer);
  Pose pose;
  ASSERT_TRUE(t.session.Push(RandomFrames(1, 17)[0].frame, &pose).ok());
  for (int s = 0; s < kStageCount; ++s) EXPECT_EQ(seen.calls[s], loaded.model.operator_count(static_cast<Stage>(s)));
  EXPECT_TRUE(seen.outputs_match);
}

TEST(Session, RejectsBadArguments) {
  const LoadedModel loaded(SmallModel(RandomModelHead::kLstm));
  Session session;
  Pose pose;
  EXPECT_EQ(session.Push(RandomFrames(1, 18)[0].frame, &pose).code(), StatusCode::kInvalidArgument);
  Model unloaded;
  model_file::AlignedBytes arena(1 << 16);
  EXPECT_EQ(session.Init(unloaded, SessionOptions(), arena.data(), arena.size()).code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(session.Init(loaded.model, Options(HeadMode::kSlidingWindow, -2), arena.data(), arena.size()).code(),
            StatusCode::kInvalidArgument);
  TestSession t(loaded.model, SessionOptions());
  Frame empty;
  EXPECT_EQ(t.session.Push(empty, &pose).code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(t.session.Push(RandomFrames(1, 19)[0].frame, nullptr).code(), StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace kestrel
