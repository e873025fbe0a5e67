// End-to-end bit accuracy: whole generated networks (the tiny backbone and GoogLeNet at a small
// input, FC and LSTM heads, both head modes) run on every kernel table this machine (or
// qemu-aarch64) runs, on one thread and on two, and every tensor of every frame must equal the
// integer reference's golden vectors (trainer/integer_reference/golden.h: every activation and state
// tensor, and the pose). The reference table is held to the same golden vectors, so each
// optimised table equals the reference table on every tensor too.
//
// The models carry packed weights (the builder's default), so the optimised conv, FC and LSTM
// kernels run; a model written without them must give the same bits through the tables'
// fallback to the reference kernels.
#include <gtest/gtest.h>

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "kestrel/kernels/select.h"
#include "kestrel/model.h"
#include "kestrel/schema/kestrel_model_generated.h"
#include "tools/host/thread_pool.h"
#include "trainer/integer_reference/golden.h"
#include "trainer/model_file/model_file.h"
#include "trainer/model_file/random_model.h"

namespace kestrel {
namespace {

using kernels::KernelChoice;
using model_file::RandomModelArch;
using model_file::RandomModelHead;

struct NetworkCase {
  const char* name;
  RandomModelArch arch;
  RandomModelHead head;
  int input_size;
  HeadMode mode;
  bool packed_weights;
};

std::vector<KernelChoice> AvailableChoices() {
  std::vector<KernelChoice> choices;
  for (const KernelChoice c : {KernelChoice::kReference, KernelChoice::kAvx2, KernelChoice::kAvx512Vnni,
                               KernelChoice::kNeon, KernelChoice::kNeonDot}) {
    if (kernels::KernelChoiceAvailable(c)) choices.push_back(c);
  }
  return choices;
}

std::vector<uint8_t> Generate(const NetworkCase& c) {
  model_file::RandomModelOptions options;
  options.arch = c.arch;
  options.head = c.head;
  options.input_size = c.input_size;
  options.seed = 11;
  options.progress = false;
  options.packed_weights = c.packed_weights;
  options.sequence_length = c.head == RandomModelHead::kLstm ? 2 : 0;  // 3 frames wrap the window
  return model_file::GenerateRandomModel(options);
}

// Weight tensors of conv, FC and LSTM operators, and how many of them carry a packed copy.
struct PackedCount {
  int weights = 0;
  int packed = 0;
};
PackedCount CountPacked(const Model& model) {
  PackedCount count;
  for (int s = 0; s < kStageCount; ++s) {
    const Stage stage = static_cast<Stage>(s);
    for (int32_t i = 0; i < model.operator_count(stage); ++i) {
      const fb::Operator& op = model.op(stage, i);
      std::vector<int32_t> weights;
      switch (op.options_type()) {
        case fb::OperatorOptions::Conv2DOptions:
        case fb::OperatorOptions::FullyConnectedOptions:
          weights = {op.inputs()->Get(1)};
          break;
        case fb::OperatorOptions::LstmCellOptions:
          weights = {op.inputs()->Get(1), op.inputs()->Get(2)};
          break;
        case fb::OperatorOptions::Pool2DOptions:
        case fb::OperatorOptions::ConcatOptions:
        case fb::OperatorOptions::PoseOutputOptions:
        case fb::OperatorOptions::NONE:
          break;
      }
      for (const int32_t w : weights) {
        ++count.weights;
        if (model.tensor(w).packing() == fb::WeightPacking::BLOCKED_16X4) ++count.packed;
      }
    }
  }
  return count;
}

class BitAccuracyTest : public ::testing::TestWithParam<NetworkCase> {};

TEST_P(BitAccuracyTest, EveryTableAndThreadCountGivesTheReferenceBitsOnEveryTensor) {
  const NetworkCase& c = GetParam();
  const std::vector<uint8_t> bytes = Generate(c);
  {
    const model_file::AlignedBytes aligned(bytes);
    Model model;
    ASSERT_TRUE(model.Load(aligned.data(), aligned.size()).ok());
    const PackedCount count = CountPacked(model);
    ASSERT_GT(count.weights, 0);
    EXPECT_EQ(count.packed, c.packed_weights ? count.weights : 0);
  }
  const int frames = 3;
  const integer_reference::GoldenSet golden = integer_reference::MakeDeterministicGolden(bytes, c.mode, 0, frames, 5);
  ASSERT_EQ(golden.frames.size(), size_t(frames));

  host::ThreadPool two_threads(2);
  for (const KernelChoice choice : AvailableChoices()) {
    for (WorkerPool* workers : {static_cast<WorkerPool*>(nullptr), static_cast<WorkerPool*>(&two_threads)}) {
      const integer_reference::GoldenReplay replay = integer_reference::ReplayGolden(bytes, golden, choice, workers);
      const std::string label =
          std::string(kernels::KernelChoiceName(choice)) + (workers == nullptr ? ", 1 thread" : ", 2 threads");
      EXPECT_EQ(replay.kernels, kernels::KernelChoiceName(choice));
      EXPECT_EQ(replay.frames, frames) << label;
      EXPECT_GT(replay.compared_values, 0) << label;
      EXPECT_EQ(replay.mismatched_values, 0) << label << ": " << replay.first_mismatch;
    }
  }
}

// Without packed copies the file is smaller by about the size of the weights.
TEST(BitAccuracy, ModelsWithoutPackedWeightsAreSmaller) {
  NetworkCase c{"", RandomModelArch::kTiny, RandomModelHead::kLstm, 40, HeadMode::kSlidingWindow, true};
  const size_t packed = Generate(c).size();
  c.packed_weights = false;
  const size_t plain = Generate(c).size();
  EXPECT_LT(plain, packed);
}

const NetworkCase kCases[] = {
    {"TinyFc", RandomModelArch::kTiny, RandomModelHead::kFullyConnected, 40, HeadMode::kSlidingWindow, true},
    {"TinyLstmWindow", RandomModelArch::kTiny, RandomModelHead::kLstm, 40, HeadMode::kSlidingWindow, true},
    {"TinyLstmCarried", RandomModelArch::kTiny, RandomModelHead::kLstm, 40, HeadMode::kCarriedState, true},
    {"TinyLstmWindowUnpacked", RandomModelArch::kTiny, RandomModelHead::kLstm, 40, HeadMode::kSlidingWindow, false},
    {"GoogLeNetFc", RandomModelArch::kGoogLeNet, RandomModelHead::kFullyConnected, 64, HeadMode::kSlidingWindow, true},
    {"GoogLeNetLstmWindow", RandomModelArch::kGoogLeNet, RandomModelHead::kLstm, 64, HeadMode::kSlidingWindow, true},
    {"GoogLeNetLstmCarried", RandomModelArch::kGoogLeNet, RandomModelHead::kLstm, 64, HeadMode::kCarriedState, true},
};

INSTANTIATE_TEST_SUITE_P(Networks, BitAccuracyTest, ::testing::ValuesIn(kCases),
                         [](const ::testing::TestParamInfo<NetworkCase>& info) { return info.param.name; });

}  // namespace
}  // namespace kestrel
