// The test-model generator: models are valid, deterministic per seed, and their activations use
// the int8 range on a real camera frame (the point of choosing scales from real statistics).
#include "trainer/model_file/random_model.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cstdlib>
#include <opencv2/imgcodecs.hpp>
#include <string>
#include <vector>

#include "kestrel/model.h"
#include "kestrel/schema/kestrel_model_generated.h"
#include "kestrel/session.h"
#include "trainer/data/bgr_frame.h"
#include "trainer/model_file/model_file.h"

namespace kestrel::model_file {
namespace {

// Per operator output: the spread (max - min) of its int8 values over one frame.
struct Spread {
  const Model* model;
  std::vector<std::string> names;
  std::vector<int> spread;
};

void RecordSpread(void* context, Stage stage, int32_t index, int32_t output, const void* data, int32_t pixel_stride) {
  auto* s = static_cast<Spread*>(context);
  const fb::Tensor& t = s->model->tensor(output);
  if (stage != Stage::kBackbone || t.type() != fb::ElementType::INT8) return;
  const auto& shape = *t.shape();
  const auto* values = static_cast<const int8_t*>(data);
  int lo = 127, hi = -128;
  for (int32_t pixel = 0; pixel < shape.Get(1) * shape.Get(2); ++pixel) {
    for (int32_t c = 0; c < shape.Get(3); ++c) {
      lo = std::min<int>(lo, values[size_t(pixel) * size_t(pixel_stride) + size_t(c)]);
      hi = std::max<int>(hi, values[size_t(pixel) * size_t(pixel_stride) + size_t(c)]);
    }
  }
  s->names.push_back(s->model->op(stage, index).name()->str());
  s->spread.push_back(hi - lo);
}

TEST(RandomModel, GoogLeNetActivationsUseTheInt8RangeOnARealFrame) {
  RandomModelOptions options;  // googlenet, lstm head, 224
  options.progress = false;
  const AlignedBytes bytes(GenerateRandomModel(options));
  Model model;
  ASSERT_TRUE(model.Load(bytes.data(), bytes.size()).ok());

  const char* data = std::getenv("KESTREL_SHARED_DATA");
  ASSERT_NE(data, nullptr);
  const cv::Mat image =
      cv::imread(std::string(data) + "/7scenes-redkitchen/seq-02/frame-000010.color.jpg", cv::IMREAD_COLOR);
  ASSERT_FALSE(image.empty());
  const Frame frame = data::BgrFrame(image);

  AlignedBytes scratch(MemoryPlan::BookkeepingBytes(model));
  MemoryReport need;
  ASSERT_TRUE(Session::Measure(model, SessionOptions(), scratch.data(), scratch.size(), &need).ok());
  AlignedBytes arena(need.arena_bytes);
  Session session;
  ASSERT_TRUE(session.Init(model, SessionOptions(), arena.data(), arena.size()).ok());
  Spread spread{&model, {}, {}};
  session.set_observer({RecordSpread, &spread});
  Pose pose;
  ASSERT_TRUE(session.Push(frame, &pose).ok());

  ASSERT_EQ(spread.spread.size(), size_t(model.operator_count(Stage::kBackbone)));
  // A layer quantized from its own range spans most of the 255 steps; a concat branch shares the
  // widest branch's range; the global average pool narrows the spread.
  std::vector<bool> concat_input(size_t(model.tensor_count()), false);
  for (int32_t i = 0; i < model.operator_count(Stage::kBackbone); ++i) {
    const fb::Operator& op = model.op(Stage::kBackbone, i);
    if (op.options_type() != fb::OperatorOptions::ConcatOptions) continue;
    for (const int32_t input : *op.inputs()) concat_input[size_t(input)] = true;
  }
  for (int32_t i = 0; i < model.operator_count(Stage::kBackbone); ++i) {
    const int32_t output = model.op(Stage::kBackbone, i).outputs()->Get(0);
    const int least = output == model.feature_tensor() ? 64 : concat_input[size_t(output)] ? 32 : 128;
    EXPECT_GE(spread.spread[size_t(i)], least)
        << spread.names[size_t(i)] << " spans only " << spread.spread[size_t(i)] << " of 255 int8 steps";
  }
}

TEST(RandomModel, SameSeedSameBytesOtherSeedOtherWeights) {
  RandomModelOptions options;
  options.arch = RandomModelArch::kTiny;
  options.input_size = 32;
  options.progress = false;
  const std::vector<uint8_t> a = GenerateRandomModel(options);
  EXPECT_EQ(a, GenerateRandomModel(options));
  options.seed = 2;
  EXPECT_NE(a, GenerateRandomModel(options));
}

TEST(RandomModel, RejectsInputsTooSmallForTheArchitecture) {
  RandomModelOptions options;
  options.input_size = 16;  // GoogLeNet's fourth max pool has nothing left to pool
  options.progress = false;
  EXPECT_THROW(GenerateRandomModel(options), std::invalid_argument);
}

}  // namespace
}  // namespace kestrel::model_file
