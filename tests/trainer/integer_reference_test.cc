// The integer reference (trainer/integer_reference/integer_reference.h) and golden vectors: the reference's
// arithmetic against hand-computed cases and against the runtime's requantization, whole models
// against the runtime tensor by tensor, and golden files that round-trip and catch a changed bit.
#include "trainer/integer_reference/integer_reference.h"

#include <gtest/gtest.h>

#include <cstdint>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include "kestrel/kernels/requantize.h"
#include "trainer/integer_reference/golden.h"
#include "trainer/integer_reference/recording_session.h"
#include "trainer/model_file/random_model.h"

namespace kestrel::integer_reference {
namespace {

constexpr int64_t kMin = std::numeric_limits<int32_t>::min();
constexpr int64_t kMax = std::numeric_limits<int32_t>::max();

TEST(IntegerReferenceArithmetic, HighMultiplyRoundsTiesUpAndSaturatesOnce) {
  using arithmetic::RoundingDoublingHighMul;
  EXPECT_EQ(RoundingDoublingHighMul(kMin, kMin), kMax);
  EXPECT_EQ(RoundingDoublingHighMul(int64_t{1} << 30, int64_t{1} << 30), int64_t{1} << 29);
  EXPECT_EQ(RoundingDoublingHighMul(1, int64_t{1} << 30), 1);    // +0.5 -> 1
  EXPECT_EQ(RoundingDoublingHighMul(-1, int64_t{1} << 30), 0);   // -0.5 -> 0 (ties towards +infinity)
  EXPECT_EQ(RoundingDoublingHighMul(-3, int64_t{1} << 30), -1);  // -1.5 -> -1
  EXPECT_EQ(RoundingDoublingHighMul(kMax, kMax), kMax - 1);
}

TEST(IntegerReferenceArithmetic, DivideByPowerOfTwoRoundsHalfAwayFromZero) {
  using arithmetic::RoundingDivideByPowerOfTwo;
  EXPECT_EQ(RoundingDivideByPowerOfTwo(5, 1), 3);
  EXPECT_EQ(RoundingDivideByPowerOfTwo(-5, 1), -3);
  EXPECT_EQ(RoundingDivideByPowerOfTwo(4, 1), 2);
  EXPECT_EQ(RoundingDivideByPowerOfTwo(-3, 2), -1);
  EXPECT_EQ(RoundingDivideByPowerOfTwo(-2, 2), -1);
  EXPECT_EQ(RoundingDivideByPowerOfTwo(1, 2), 0);
  EXPECT_EQ(RoundingDivideByPowerOfTwo(kMin, 31), -1);
  EXPECT_EQ(RoundingDivideByPowerOfTwo(kMax, 31), 1);
  EXPECT_EQ(RoundingDivideByPowerOfTwo(7, 0), 7);
}

// Two implementations of one definition: the reference's floor divisions and the runtime's
// gemmlowp primitives must agree on every input, corner cases first.
TEST(IntegerReferenceArithmetic, RequantizationEqualsTheRuntimes) {
  std::mt19937_64 rng(5);
  const int64_t accumulators[] = {kMin, kMin + 1, -1, 0, 1, kMax - 1, kMax, int64_t{1} << 30, -(int64_t{1} << 30)};
  const int64_t multipliers[] = {int64_t{1} << 30, (int64_t{1} << 30) + 1, kMax, 1518500250};
  int checked = 0;
  for (int64_t acc : accumulators) {
    for (int64_t m : multipliers) {
      for (int shift = kernels::kMinRequantShift; shift <= kernels::kMaxRequantShift; ++shift) {
        ASSERT_EQ(arithmetic::MultiplyByQuantizedMultiplier(acc, m, shift),
                  kernels::MultiplyByQuantizedMultiplier(int32_t(acc), int32_t(m), shift))
            << acc << " " << m << " " << shift;
        ++checked;
      }
    }
  }
  std::uniform_int_distribution<int64_t> any(kMin, kMax), multiplier(int64_t{1} << 30, kMax);
  std::uniform_int_distribution<int> shift(kernels::kMinRequantShift, kernels::kMaxRequantShift);
  for (int i = 0; i < 200000; ++i, ++checked) {
    const int64_t acc = any(rng), m = multiplier(rng);
    const int s = shift(rng);
    ASSERT_EQ(arithmetic::MultiplyByQuantizedMultiplier(acc, m, s),
              kernels::MultiplyByQuantizedMultiplier(int32_t(acc), int32_t(m), s));
  }
  EXPECT_GT(checked, 200000);
}

std::vector<std::vector<int8_t>> RandomInputs(const std::vector<uint8_t>& model, int frames, uint32_t seed) {
  RecordingSession probe(model, HeadMode::kCarriedState, 0);
  const fb::Tensor& input = probe.model().tensor(probe.model().input_tensor());
  std::mt19937 rng(seed);
  std::uniform_int_distribution<int> value(-128, 127);
  std::vector<std::vector<int8_t>> inputs(size_t(frames), std::vector<int8_t>(size_t(ElementCount(input))));
  for (auto& frame : inputs) {
    for (auto& v : frame) v = static_cast<int8_t>(value(rng));
  }
  return inputs;
}

struct ModelCase {
  model_file::RandomModelHead head;
  HeadMode mode;
  const char* name;
};

class ReferenceVersusRuntime : public testing::TestWithParam<ModelCase> {};

// Every tensor of every frame, the LSTM state across frames included.
TEST_P(ReferenceVersusRuntime, EveryTensorOfEveryFrameIsEqual) {
  model_file::RandomModelOptions options;
  options.arch = model_file::RandomModelArch::kTiny;
  options.head = GetParam().head;
  options.input_size = 48;
  options.sequence_length = 3;
  options.progress = false;
  const std::vector<uint8_t> model = model_file::GenerateRandomModel(options);
  RecordingSession runtime(model, GetParam().mode, 0);
  IntegerReference reference(model, GetParam().mode, 0);
  int64_t compared = 0;
  for (const std::vector<int8_t>& input : RandomInputs(model, 6, 3)) {
    const std::array<int32_t, 7> runtime_pose = runtime.Push(input);
    const std::array<int32_t, 7> reference_pose = reference.Push(input);
    EXPECT_EQ(runtime_pose, reference_pose);
    for (const auto& [index, values] : runtime.tensors()) {
      ASSERT_EQ(values, reference.tensor(index)) << "tensor " << index;
      compared += static_cast<int64_t>(values.size());
    }
  }
  EXPECT_GT(compared, 10000);
}

INSTANTIATE_TEST_SUITE_P(
    Heads, ReferenceVersusRuntime,
    testing::Values(ModelCase{model_file::RandomModelHead::kFullyConnected, HeadMode::kSlidingWindow, "fc"},
                    ModelCase{model_file::RandomModelHead::kLstm, HeadMode::kSlidingWindow, "lstm_window"},
                    ModelCase{model_file::RandomModelHead::kLstm, HeadMode::kCarriedState, "lstm_carried"}),
    [](const testing::TestParamInfo<ModelCase>& info) { return std::string(info.param.name); });

TEST(Golden, RoundTripsAndReplaysWithoutMismatch) {
  model_file::RandomModelOptions options;
  options.arch = model_file::RandomModelArch::kTiny;
  options.input_size = 40;
  options.progress = false;
  const std::vector<uint8_t> model = model_file::GenerateRandomModel(options);
  const GoldenSet golden = MakeGolden(model, HeadMode::kSlidingWindow, 0, RandomInputs(model, 4, 9), {"a", "b"});
  const GoldenSet parsed = ParseGolden(SerializeGolden(golden, model), model);
  ASSERT_EQ(parsed.frames.size(), 4u);
  EXPECT_EQ(parsed.window, golden.window);
  for (size_t f = 0; f < 4; ++f) {
    EXPECT_EQ(parsed.frames[f].input, golden.frames[f].input);
    EXPECT_EQ(parsed.frames[f].tensors, golden.frames[f].tensors);
    EXPECT_EQ(parsed.frames[f].pose, golden.frames[f].pose);
  }
  EXPECT_EQ(parsed.frames[1].source, "b");
  const GoldenReplay replay = ReplayGolden(model, parsed);
  EXPECT_EQ(replay.frames, 4);
  EXPECT_EQ(replay.mismatched_values, 0) << replay.first_mismatch;
  EXPECT_GT(replay.compared_values, 1000);
}

TEST(Golden, ReplayNamesAChangedValue) {
  model_file::RandomModelOptions options;
  options.arch = model_file::RandomModelArch::kTiny;
  options.input_size = 40;
  options.progress = false;
  const std::vector<uint8_t> model = model_file::GenerateRandomModel(options);
  GoldenSet golden = MakeGolden(model, HeadMode::kSlidingWindow, 0, RandomInputs(model, 2, 4), {});
  auto& [index, values] = *golden.frames[1].tensors.begin();
  values[3] += 1;
  const GoldenReplay replay = ReplayGolden(model, golden);
  EXPECT_EQ(replay.mismatched_values, 1);
  EXPECT_EQ(replay.max_abs_diff, 1);
  EXPECT_NE(replay.first_mismatch.find("frame 1"), std::string::npos) << replay.first_mismatch;
  EXPECT_NE(replay.first_mismatch.find("element 3"), std::string::npos) << replay.first_mismatch;
  (void)index;
}

TEST(Golden, RefusesAnotherModelsVectors) {
  model_file::RandomModelOptions options;
  options.arch = model_file::RandomModelArch::kTiny;
  options.input_size = 40;
  options.progress = false;
  const std::vector<uint8_t> model = model_file::GenerateRandomModel(options);
  options.seed = 2;
  const std::vector<uint8_t> other = model_file::GenerateRandomModel(options);
  const GoldenSet golden = MakeGolden(model, HeadMode::kSlidingWindow, 0, RandomInputs(model, 1, 4), {});
  EXPECT_THROW(ParseGolden(SerializeGolden(golden, model), other), std::runtime_error);
  EXPECT_THROW(ReplayGolden(other, golden), std::runtime_error);
  EXPECT_THROW(ParseGolden(std::vector<uint8_t>(64, 7), model), std::runtime_error);
}

}  // namespace
}  // namespace kestrel::integer_reference
