// The model writer: requantization multipliers, the folded input normalisation (checked through
// the runtime's own preprocessing), alignment, atomic files, and the verification on Finish.
#include "trainer/model_file/model_builder.h"
#include "trainer/model_file/input_spec.h"

#include <gtest/gtest.h>

#include <unistd.h>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

#include "kestrel/model.h"
#include "kestrel/preprocess.h"
#include "trainer/model_file/model_file.h"
#include "trainer/model_file/random_model.h"

namespace kestrel::model_file {
namespace {

double Decode(const QuantizedMultiplier& q) { return std::ldexp(double(q.multiplier), q.shift - 31); }

TEST(QuantizeMultiplier, ExactPowersAndRounding) {
  EXPECT_EQ(QuantizeMultiplier(1.0).multiplier, 1 << 30);
  EXPECT_EQ(QuantizeMultiplier(1.0).shift, 1);
  EXPECT_EQ(QuantizeMultiplier(0.5).shift, 0);
  EXPECT_EQ(QuantizeMultiplier(std::ldexp(1.0, -31)).shift, -30);
  // Just below a power of two the fraction rounds up to 2^31: it becomes 2^30 with shift + 1.
  const QuantizedMultiplier up = QuantizeMultiplier(1.0 - std::ldexp(1.0, -34));
  EXPECT_EQ(up.multiplier, 1 << 30);
  EXPECT_EQ(up.shift, 1);
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> exponent(-30.0, 30.0);
  for (int i = 0; i < 10000; ++i) {
    const double m = std::pow(2.0, exponent(rng));
    const QuantizedMultiplier q = QuantizeMultiplier(m);
    EXPECT_GE(q.multiplier, 1 << 30);
    EXPECT_NEAR(Decode(q) / m, 1.0, std::ldexp(1.0, -30));
  }
}

TEST(QuantizeMultiplier, RejectsWhatTheRuntimeCannotRepresent) {
  EXPECT_THROW(QuantizeMultiplier(0.0), std::invalid_argument);
  EXPECT_THROW(QuantizeMultiplier(-1.0), std::invalid_argument);
  EXPECT_THROW(QuantizeMultiplier(std::nan("")), std::invalid_argument);
  EXPECT_THROW(QuantizeMultiplier(std::ldexp(1.0, 40)), std::invalid_argument);
  EXPECT_THROW(QuantizeMultiplier(std::ldexp(1.0, -40)), std::invalid_argument);
}

// The model's input spec carries the one fold of the training input (data::MakeInputTransform).
TEST(MakeInputSpec, CopiesTheFoldedTransform) {
  data::InputConfig config;
  config.width = 96;
  config.height = 64;
  config.resize = data::InputResize::kCrop;
  const fb::InputSpecT spec = MakeInputSpec(config);
  const InputTransform transform = data::MakeInputTransform(config);
  EXPECT_EQ(spec.width, 96);
  EXPECT_EQ(spec.height, 64);
  EXPECT_EQ(spec.resize, fb::ResizeMode::CENTER_CROP);
  EXPECT_EQ(spec.resize_shorter_side, transform.resize_shorter_side);
  ASSERT_EQ(spec.pixel_multiplier_q16.size(), 3u);
  for (int c = 0; c < 3; ++c) {
    EXPECT_EQ(spec.pixel_multiplier_q16[size_t(c)], transform.pixel_multiplier_q16[c]);
    EXPECT_EQ(spec.pixel_offset_q16[size_t(c)], transform.pixel_offset_q16[c]);
    EXPECT_EQ(spec.mean[size_t(c)], config.mean[size_t(c)]);
    EXPECT_EQ(spec.std[size_t(c)], config.std_dev[size_t(c)]);
  }
  config.order = ChannelOrder::kGray;
  EXPECT_EQ(MakeInputSpec(config).color_order, fb::ColorOrder::GRAY);
  EXPECT_EQ(MakeInputSpec(config).pixel_multiplier_q16.size(), 1u);
  EXPECT_EQ(spec.resample, fb::ResampleFilter::AREA_WHEN_REDUCING);  // InputConfig's default
  config.resample = ResampleFilter::kBilinear;
  EXPECT_EQ(MakeInputSpec(config).resample, fb::ResampleFilter::BILINEAR);
}

// Every file is format 3 (its file CRC is required), whichever resample rule it holds.
TEST(ModelBuilder, EveryFileIsFormat3WithItsFileCrc) {
  RandomModelOptions options;
  options.arch = RandomModelArch::kTiny;
  options.head = RandomModelHead::kFullyConnected;
  options.input_size = 32;
  options.progress = false;
  for (const ResampleFilter resample : {ResampleFilter::kBilinear, ResampleFilter::kAreaWhenReducing}) {
    options.resample = resample;
    const std::vector<uint8_t> bytes = GenerateRandomModel(options);
    const fb::Model* model = fb::GetModel(bytes.data());
    const bool area = resample == ResampleFilter::kAreaWhenReducing;
    EXPECT_EQ(model->format_version(), 3u);
    ASSERT_TRUE(model->file_crc32().has_value());
    const model_file::AlignedBytes aligned(bytes);
    Model loaded;
    ASSERT_TRUE(loaded.Load(aligned.data(), aligned.size()).ok());
    uint32_t crc = 0;
    ASSERT_TRUE(loaded.ComputeFileCrc(&crc));
    EXPECT_EQ(crc, *model->file_crc32());
    EXPECT_EQ(loaded.integrity_coverage(), IntegrityCoverage::kWholeFile);
    EXPECT_EQ(model->input()->resample(), area ? fb::ResampleFilter::AREA_WHEN_REDUCING : fb::ResampleFilter::BILINEAR);
  }
}

TEST(ModelFile, AtomicWriteAndAlignedRead) {
  const std::string path = "/tmp/kestrel_model_file_test_" + std::to_string(::getpid());
  const std::vector<uint8_t> first(1000, 7), second(33, 9);
  WriteFileAtomically(path, first);
  WriteFileAtomically(path, second);  // replaces
  const AlignedBytes read = ReadFileAligned(path);
  ASSERT_EQ(read.size(), second.size());
  EXPECT_EQ(reinterpret_cast<uintptr_t>(read.data()) % AlignedBytes::kAlignment, 0u);
  EXPECT_TRUE(std::equal(second.begin(), second.end(), read.data()));
  EXPECT_NE(access((path + ".tmp." + std::to_string(::getpid())).c_str(), F_OK), 0);  // no temporary left
  std::remove(path.c_str());
  EXPECT_THROW(ReadFileAligned(path), std::runtime_error);
  EXPECT_THROW(WriteFileAtomically("/nonexistent-dir/model.kestrel", first), std::runtime_error);
}

// The C array holds the model's bytes in order and nothing else, under the asked name, with its
// size; a name that is not a C identifier is refused. (tools/onboard-examples.sh compiles one into
// the C example and checks that it gives the model file's poses.)
TEST(ModelFile, CSourceHoldsTheBytesUnderTheName) {
  std::vector<uint8_t> bytes(1000);
  for (size_t i = 0; i < bytes.size(); ++i) bytes[i] = static_cast<uint8_t>((i * 37 + 11) % 256);
  const std::string source = ModelAsCSource(bytes.data(), bytes.size(), "flight_model");
  EXPECT_NE(source.find("__attribute__((aligned(64)))"), std::string::npos);
  const size_t open = source.find("const unsigned char flight_model[1000] = {");
  ASSERT_NE(open, std::string::npos) << source.substr(0, 600);
  const size_t close = source.find("};", open);
  ASSERT_NE(close, std::string::npos);
  std::vector<uint8_t> parsed;
  const char* p = source.c_str() + source.find('{', open) + 1;
  const char* end = source.c_str() + close;
  while (p < end) {
    char* next = nullptr;
    const unsigned long value = std::strtoul(p, &next, 16);
    if (next == p) break;
    parsed.push_back(static_cast<uint8_t>(value));
    p = next + 1;  // the comma
  }
  EXPECT_EQ(parsed, bytes);
  EXPECT_NE(source.find("const size_t flight_model_size = 1000;", close), std::string::npos);
  for (const char* bad : {"", "9lives", "model-bytes", "a b"}) {
    EXPECT_THROW(ModelAsCSource(bytes.data(), bytes.size(), bad), std::invalid_argument) << bad;
  }
  EXPECT_THROW(ModelAsCSource(bytes.data(), 0, "empty"), std::invalid_argument);
}

TEST(ModelBuilder, FinishRejectsWhatTheRuntimeRejects) {
  ModelBuilder builder;  // no input spec, no operators
  EXPECT_THROW(builder.Finish(), std::runtime_error);
  ModelBuilder other;
  EXPECT_THROW(other.AddWeights("w", {4, 2}, std::vector<int8_t>(8), {1.0f, 2.0f}), std::invalid_argument);
  EXPECT_THROW(other.AddConcat(Stage::kBackbone, "c", {5}, 6), std::invalid_argument);
}

TEST(ModelBuilder, WritesAlignedBuffersWithTheCrc) {
  RandomModelOptions options;
  options.arch = RandomModelArch::kTiny;
  options.input_size = 32;
  options.progress = false;
  const AlignedBytes bytes(GenerateRandomModel(options));
  Model model;
  ASSERT_TRUE(model.Load(bytes.data(), bytes.size()).ok());
  EXPECT_EQ(model.ComputeWeightsCrc(), model.fb().weights_crc32());
  for (const fb::Buffer* buffer : *model.fb().buffers()) {
    if (buffer->data() == nullptr || buffer->data()->size() == 0) continue;
    EXPECT_EQ(reinterpret_cast<uintptr_t>(buffer->data()->data()) % 64, 0u);
  }
}

// Every conv, FC and LSTM weight tensor gets exactly one packed copy (the verifier in Finish
// checks its bytes); with packed_weights off there are none, and the buffers are the canonical ones.
TEST(ModelBuilder, PacksTheWeightsOfEveryMatrixOperatorUnlessAskedNotTo) {
  for (const bool packed : {true, false}) {
    for (const RandomModelHead head : {RandomModelHead::kFullyConnected, RandomModelHead::kLstm}) {
      RandomModelOptions options;
      options.arch = RandomModelArch::kTiny;
      options.head = head;
      options.input_size = 32;
      options.progress = false;
      options.packed_weights = packed;
      const AlignedBytes bytes(GenerateRandomModel(options));
      Model model;
      ASSERT_TRUE(model.Load(bytes.data(), bytes.size()).ok());
      int weights = 0, with_copy = 0;
      for (int s = 0; s < kStageCount; ++s) {
        for (int32_t i = 0; i < model.operator_count(static_cast<Stage>(s)); ++i) {
          const fb::Operator& op = model.op(static_cast<Stage>(s), i);
          const int matrices = op.options_type() == fb::OperatorOptions::LstmCellOptions ? 2
                               : op.options_type() == fb::OperatorOptions::Conv2DOptions ||
                                       op.options_type() == fb::OperatorOptions::FullyConnectedOptions
                                   ? 1
                                   : 0;
          for (int m = 1; m <= matrices; ++m) {
            const fb::Tensor& t = model.tensor(op.inputs()->Get(m));
            ++weights;
            if (t.packing() == fb::WeightPacking::BLOCKED_16X4 && t.packed_buffer() != 0) ++with_copy;
          }
        }
      }
      EXPECT_GT(weights, 0);
      EXPECT_EQ(with_copy, packed ? weights : 0) << (head == RandomModelHead::kLstm ? "lstm" : "fc");
      int packed_buffers = 0;
      for (int32_t i = 0; i < model.tensor_count(); ++i) packed_buffers += model.tensor(i).packed_buffer() != 0;
      // No other tensor points to a packed copy.
      EXPECT_EQ(packed_buffers, packed ? weights : 0);
    }
  }
}

}  // namespace
}  // namespace kestrel::model_file
