// Model::Load on hostile input: every truncation, random byte flips, and one targeted breakage
// per rule of the verifier (docs/model-format.md, "What the verifier checks"). Every broken file
// must give an error Status naming what is wrong; nothing may crash (the suite runs under
// ASan + UBSan too).
#include <gtest/gtest.h>

#include <cstring>
#include <functional>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include "kestrel/crc32.h"
#include "kestrel/model.h"
#include "kestrel/schema/kestrel_model_generated.h"
#include "kestrel/session.h"
#include "model_test_support.h"

namespace kestrel {
namespace {

using model_file::RandomModelHead;
using testing::LoadedModel;
using testing::SmallModel;

const std::vector<uint8_t>& LstmModel() {
  static const std::vector<uint8_t> bytes = SmallModel(RandomModelHead::kLstm);
  return bytes;
}

Status LoadBytes(const std::vector<uint8_t>& bytes, const LoadOptions& options = LoadOptions()) {
  const model_file::AlignedBytes aligned(bytes);
  Model model;
  return model.Load(aligned.data(), aligned.size(), options);
}

std::unique_ptr<fb::ModelT> Unpack(const std::vector<uint8_t>& bytes) {
  return std::unique_ptr<fb::ModelT>(fb::GetModel(bytes.data())->UnPack());
}

// The small LSTM model changed by `mutate`, serialised again with a matching CRC.
Status LoadMutated(const std::function<void(fb::ModelT&)>& mutate) {
  auto model = Unpack(LstmModel());
  mutate(*model);
  model->weights_crc32 = model_file::WeightsCrc(*model);
  return LoadBytes(model_file::Serialize(*model));
}

fb::OperatorT& FirstOp(fb::ModelT& model, fb::OperatorOptions type) {
  for (auto* list : {&model.backbone, &model.head_recurrent, &model.head_readout}) {
    for (auto& op : *list) {
      if (op->options.type == type) return *op;
    }
  }
  throw std::runtime_error("no such operator");
}

fb::TensorT& TensorOf(fb::ModelT& model, int32_t index) { return *model.tensors.at(size_t(index)); }

#define EXPECT_REJECTED(status, expected_code, fragment)                                                   \
  do {                                                                                                     \
    const Status s_ = (status);                                                                            \
    EXPECT_EQ(s_.code(), (expected_code)) << s_.message();                                                 \
    EXPECT_NE(std::string(s_.message()).find(fragment), std::string::npos) << "message: " << s_.message(); \
  } while (0)

TEST(ModelVerifier, AcceptsGeneratedModels) {
  EXPECT_TRUE(LoadBytes(LstmModel()).ok());
  EXPECT_TRUE(LoadBytes(SmallModel(RandomModelHead::kFullyConnected)).ok());
}

TEST(ModelVerifier, BuffersAreAlignedInTheFile) {
  const LoadedModel loaded(LstmModel());
  for (const fb::Buffer* buffer : *loaded.model.fb().buffers()) {
    if (buffer->data() == nullptr || buffer->data()->size() == 0) continue;
    EXPECT_EQ(size_t(buffer->data()->data() - loaded.bytes.data()) % Model::kBufferAlignment, 0u);
  }
}

TEST(ModelVerifier, EveryTruncationIsAnError) {
  const std::vector<uint8_t>& bytes = LstmModel();
  const model_file::AlignedBytes aligned(bytes);
  for (size_t size = 0; size < bytes.size(); ++size) {
    Model model;
    const Status status = model.Load(aligned.data(), size);
    ASSERT_FALSE(status.ok()) << "a model truncated to " << size << " of " << bytes.size() << " bytes loaded";
    EXPECT_FALSE(model.loaded());
  }
}

// A flipped byte inside a weight buffer must be caught by the CRC; anywhere else it must give an
// error or a model that verifies and then runs (names, metadata and padding carry no meaning to
// the runtime, so a flip there can leave a valid model).
TEST(ModelVerifier, RandomByteFlipsGiveAnErrorOrAUsableModel) {
  const std::vector<uint8_t>& original = LstmModel();
  model_file::AlignedBytes bytes(original);
  std::vector<bool> in_weights(original.size(), false);
  {
    const LoadedModel loaded(original);
    for (const fb::Buffer* buffer : *loaded.model.fb().buffers()) {
      if (buffer->data() == nullptr) continue;
      const size_t begin = size_t(buffer->data()->data() - loaded.bytes.data());
      for (size_t i = 0; i < buffer->data()->size(); ++i) in_weights[begin + i] = true;
    }
  }
  std::mt19937 rng(2024);
  std::uniform_int_distribution<size_t> position(0, original.size() - 1);
  std::uniform_int_distribution<int> bits(1, 255);
  const auto frames = testing::RandomFrames(1, 5);
  int errors = 0, usable = 0;
  for (int trial = 0; trial < 10000; ++trial) {
    const size_t at = position(rng);
    bytes.data()[at] = static_cast<uint8_t>(original[at] ^ bits(rng));
    Model model;
    const Status status = model.Load(bytes.data(), bytes.size());
    if (in_weights[at]) {
      EXPECT_EQ(status.code(), StatusCode::kCorruptWeights) << "flip at " << at << ": " << status.message();
    }
    if (status.ok()) {
      ++usable;
      testing::TestSession run(model, SessionOptions());
      Pose pose;
      EXPECT_TRUE(run.session.Push(frames[0].frame, &pose).ok());
    } else {
      ++errors;
      EXPECT_GT(std::strlen(status.message()), 0u);
    }
    bytes.data()[at] = original[at];
  }
  RecordProperty("errors", errors);
  RecordProperty("usable", usable);
  EXPECT_EQ(errors + usable, 10000);
  EXPECT_GT(errors, 7000) << "most bytes of a model matter";
}

TEST(ModelVerifier, RejectsNullAndMisalignedData) {
  Model model;
  EXPECT_EQ(model.Load(nullptr, 100).code(), StatusCode::kInvalidArgument);
  const std::vector<uint8_t>& bytes = LstmModel();
  model_file::AlignedBytes shifted(bytes.size() + 1);
  std::memcpy(shifted.data() + 1, bytes.data(), bytes.size());
  EXPECT_REJECTED(model.Load(shifted.data() + 1, bytes.size()), StatusCode::kInvalidArgument, "aligned");
}

TEST(ModelVerifier, RejectsWrongIdentifier) {
  std::vector<uint8_t> bytes = LstmModel();
  std::memcpy(bytes.data() + 4, "TFL3", 4);
  EXPECT_REJECTED(LoadBytes(bytes), StatusCode::kInvalidModel, "identifier 'TFL3'");
}

TEST(ModelVerifier, RejectsUnknownFormatVersions) {
  EXPECT_REJECTED(LoadMutated([](fb::ModelT& m) { m.format_version = 4; }), StatusCode::kUnsupported,
                  "format_version 4, this runtime reads versions 1..3");
  EXPECT_REJECTED(LoadMutated([](fb::ModelT& m) { m.format_version = 0; }), StatusCode::kInvalidModel,
                  "format_version 0");
}

TEST(ModelVerifier, RejectsCorruptWeightsUnlessAskedNotToCheck) {
  auto model = Unpack(LstmModel());
  model->buffers.at(1)->data.at(0) ^= 0x01;
  const std::vector<uint8_t> bytes = model_file::Serialize(*model);  // CRC left as it was
  EXPECT_REJECTED(LoadBytes(bytes), StatusCode::kCorruptWeights, "CRC");
  LoadOptions no_crc;
  no_crc.check_weights_crc = false;
  EXPECT_TRUE(LoadBytes(bytes, no_crc).ok());
}

TEST(ModelVerifier, RejectsOutOfRangeIndices) {
  EXPECT_REJECTED(LoadMutated([](fb::ModelT& m) { m.backbone.at(0)->inputs.at(0) = 9999; }), StatusCode::kInvalidModel,
                  "backbone[0] 'conv1' (Conv2D): input 0 is tensor 9999, out of range");
  EXPECT_REJECTED(LoadMutated([](fb::ModelT& m) { m.head_readout.at(0)->outputs.at(0) = -3; }),
                  StatusCode::kInvalidModel, "out of range");
  EXPECT_REJECTED(LoadMutated([](fb::ModelT& m) { m.input_tensor = -1; }), StatusCode::kInvalidModel,
                  "input_tensor = -1");
  EXPECT_REJECTED(LoadMutated([](fb::ModelT& m) { m.tensors.at(0)->buffer = 5000; }), StatusCode::kInvalidModel,
                  "buffer 5000 out of range");
}

TEST(ModelVerifier, RejectsInconsistentShapes) {
  // conv1's output one row taller than its input and geometry give.
  EXPECT_REJECTED(LoadMutated([](fb::ModelT& m) { TensorOf(m, m.backbone.at(0)->outputs[0]).shape[1] += 1; }),
                  StatusCode::kInvalidModel, "backbone[0] 'conv1' (Conv2D): output 'conv1'");
  // A concat whose output has one channel fewer than its inputs together.
  EXPECT_REJECTED(LoadMutated([](fb::ModelT& m) {
                    fb::OperatorT& concat = FirstOp(m, fb::OperatorOptions::ConcatOptions);
                    TensorOf(m, concat.outputs[0]).shape[3] -= 1;
                  }),
                  StatusCode::kInvalidModel, "channels together");
  // Pool geometry that no longer gives the declared size.
  EXPECT_REJECTED(LoadMutated([](fb::ModelT& m) {
                    FirstOp(m, fb::OperatorOptions::Pool2DOptions).options.AsPool2DOptions()->ceil_mode = false;
                  }),
                  StatusCode::kInvalidModel, "'maxpool1' (Pool2D): output");
  // An LSTM whose input weights do not match the feature size.
  EXPECT_REJECTED(LoadMutated([](fb::ModelT& m) {
                    fb::TensorT& wx = TensorOf(m, FirstOp(m, fb::OperatorOptions::LstmCellOptions).inputs[1]);
                    wx.shape = {wx.shape[1], wx.shape[0]};
                  }),
                  StatusCode::kInvalidModel, "input_weights");
  // A constant whose buffer is shorter than its shape.
  EXPECT_REJECTED(LoadMutated([](fb::ModelT& m) { m.buffers.at(1)->data.pop_back(); }), StatusCode::kInvalidModel,
                  "holds");
}

TEST(ModelVerifier, RejectsBadQuantization) {
  EXPECT_REJECTED(LoadMutated([](fb::ModelT& m) {
                    fb::OperatorT& pool = FirstOp(m, fb::OperatorOptions::Pool2DOptions);
                    TensorOf(m, pool.outputs[0]).quantization->scale[0] *= 2;
                  }),
                  StatusCode::kInvalidModel, "pools keep the input's quantization");
  EXPECT_REJECTED(LoadMutated([](fb::ModelT& m) {
                    fb::OperatorT& concat = FirstOp(m, fb::OperatorOptions::ConcatOptions);
                    auto& zero_point = TensorOf(m, concat.inputs[0]).quantization->zero_point[0];
                    zero_point += zero_point < 100 ? 1 : -1;
                  }),
                  StatusCode::kInvalidModel, "concat inputs share its quantization");
  EXPECT_REJECTED(LoadMutated([](fb::ModelT& m) {
                    auto& q = *TensorOf(m, m.backbone.at(0)->inputs[1]).quantization;
                    q.scale.pop_back();
                    q.zero_point.pop_back();
                  }),
                  StatusCode::kInvalidModel, "scales for");
  EXPECT_REJECTED(
      LoadMutated([](fb::ModelT& m) { TensorOf(m, m.backbone.at(0)->inputs[1]).quantization->scale[0] = -1; }),
      StatusCode::kInvalidModel, "positive");
  EXPECT_REJECTED(
      LoadMutated([](fb::ModelT& m) { TensorOf(m, m.backbone.at(0)->inputs[0]).quantization->zero_point[0] = 300; }),
      StatusCode::kInvalidModel, "zero_point[0] = 300");
}

TEST(ModelVerifier, RejectsRequantizationThatDisagreesWithTheScales) {
  EXPECT_REJECTED(LoadMutated([](fb::ModelT& m) {
                    int32_t& multiplier = m.backbone.at(0)->options.AsConv2DOptions()->requant->multiplier[0];
                    multiplier += multiplier > (1 << 30) + 8192 ? -4096 : 4096;
                  }),
                  StatusCode::kInvalidModel, "but the scales give");
  EXPECT_REJECTED(
      LoadMutated([](fb::ModelT& m) { m.backbone.at(0)->options.AsConv2DOptions()->requant->multiplier[0] = 1 << 29; }),
      StatusCode::kInvalidModel, "outside [2^30, 2^31)");
  EXPECT_REJECTED(
      LoadMutated([](fb::ModelT& m) { m.backbone.at(0)->options.AsConv2DOptions()->requant->shift[0] = 40; }),
      StatusCode::kInvalidModel, "shift[0] = 40");
  EXPECT_REJECTED(
      LoadMutated([](fb::ModelT& m) {
        FirstOp(m, fb::OperatorOptions::LstmCellOptions).options.AsLstmCellOptions()->input_requant->shift.pop_back();
      }),
      StatusCode::kInvalidModel, "input_requant");
}

TEST(ModelVerifier, RejectsWeightsOutsideTheSymmetricRange) {
  EXPECT_REJECTED(
      LoadMutated([](fb::ModelT& m) { m.buffers.at(TensorOf(m, m.backbone.at(0)->inputs[1]).buffer)->data[5] = 0x80; }),
      StatusCode::kInvalidModel, "holds -128 at element 5");
}

TEST(ModelVerifier, RejectsAccumulatorsThatCouldOverflow) {
  EXPECT_REJECTED(LoadMutated([](fb::ModelT& m) {
                    auto& bias = m.buffers.at(TensorOf(m, m.backbone.at(0)->inputs[2]).buffer)->data;
                    const int32_t huge = INT32_MAX - 1000;
                    std::memcpy(bias.data(), &huge, sizeof huge);
                  }),
                  StatusCode::kInvalidModel, "can overflow int32");
}

TEST(ModelVerifier, RejectsWrongRoles) {
  EXPECT_REJECTED(LoadMutated([](fb::ModelT& m) { TensorOf(m, m.backbone.at(0)->inputs[1]).buffer = 0; }),
                  StatusCode::kInvalidModel, "has no constant data");
  EXPECT_REJECTED(LoadMutated([](fb::ModelT& m) {
                    TensorOf(m, FirstOp(m, fb::OperatorOptions::LstmCellOptions).inputs[4]).is_state = false;
                  }),
                  StatusCode::kInvalidModel, "is not marked is_state");
  EXPECT_REJECTED(LoadMutated([](fb::ModelT& m) {
                    // Both cells on one state.
                    m.head_recurrent.at(1)->inputs[4] = m.head_recurrent.at(0)->inputs[4];
                  }),
                  StatusCode::kInvalidModel, "already the state of another operator");
}

TEST(ModelVerifier, RejectsTensorsReadBeforeTheyAreWritten) {
  EXPECT_REJECTED(LoadMutated([](fb::ModelT& m) { std::swap(m.backbone.at(0), m.backbone.at(1)); }),
                  StatusCode::kInvalidModel, "is read before any operator produces it");
  EXPECT_REJECTED(LoadMutated([](fb::ModelT& m) {
                    m.head_recurrent.at(1)->outputs[0] = m.head_recurrent.at(0)->outputs[0];  // written twice
                  }),
                  StatusCode::kInvalidModel, "already written");
}

TEST(ModelVerifier, EnforcesStageRules) {
  EXPECT_REJECTED(LoadMutated([](fb::ModelT& m) { m.head_readout.at(0)->inputs[0] = m.backbone.at(0)->outputs[0]; }),
                  StatusCode::kInvalidModel, "belongs to the backbone");
  EXPECT_REJECTED(LoadMutated([](fb::ModelT& m) {
                    m.backbone.push_back(std::move(m.head_recurrent.back()));
                    m.head_recurrent.pop_back();
                  }),
                  StatusCode::kInvalidModel, "not allowed in backbone");
  EXPECT_REJECTED(LoadMutated([](fb::ModelT& m) { m.head_readout.pop_back(); }), StatusCode::kInvalidModel,
                  "must end with its only PoseOutput");
  EXPECT_REJECTED(LoadMutated([](fb::ModelT& m) { m.feature_tensor = m.input_tensor; }), StatusCode::kInvalidModel,
                  "backbone ends with tensor");
  EXPECT_REJECTED(LoadMutated([](fb::ModelT& m) { m.output_tensor = m.feature_tensor; }), StatusCode::kInvalidModel,
                  "output_tensor");
  EXPECT_REJECTED(LoadMutated([](fb::ModelT& m) { m.sequence_length = 0; }), StatusCode::kInvalidModel,
                  "sequence_length = 0");
}

TEST(ModelVerifier, RejectsUnknownOperatorTypes) {
  EXPECT_REJECTED(LoadMutated([](fb::ModelT& m) {
                    m.head_readout.at(0)->options.Reset();
                    m.head_readout.at(0)->options.type = static_cast<fb::OperatorOptions>(7);
                  }),
                  StatusCode::kUnsupported, "unknown to this runtime");
}

TEST(ModelVerifier, ChecksTheInputSpecAgainstTheInputTensor) {
  EXPECT_REJECTED(LoadMutated([](fb::ModelT& m) { m.input->width += 1; }), StatusCode::kInvalidModel, "input spec");
  EXPECT_REJECTED(LoadMutated([](fb::ModelT& m) { m.input->color_order = fb::ColorOrder::GRAY; }),
                  StatusCode::kInvalidModel, "channels = 3");
  EXPECT_REJECTED(LoadMutated([](fb::ModelT& m) { m.input->pixel_offset_q16.pop_back(); }), StatusCode::kInvalidModel,
                  "pixel_offset_q16");
}

TEST(ModelVerifier, ChecksThePoseCovariance) {
  auto set = [](std::vector<float> position, std::vector<float> orientation, int32_t frames) {
    return [=](fb::ModelT& m) {
      m.pose_covariance = std::make_unique<fb::PoseCovarianceT>();
      m.pose_covariance->position_variance = position;
      m.pose_covariance->orientation_variance = orientation;
      m.pose_covariance->held_out_frames = frames;
    };
  };
  EXPECT_TRUE(LoadMutated(set({0.1f, 0.2f, 0.3f}, {0, 0, 0.01f}, 10)).ok());
  EXPECT_REJECTED(LoadMutated(set({0.1f, 0.2f}, {0, 0, 0}, 10)), StatusCode::kInvalidModel,
                  "pose_covariance.position_variance has 2 values, expected 3");
  EXPECT_REJECTED(LoadMutated(set({0.1f, 0.2f, 0.3f}, {0, -1, 0}, 10)), StatusCode::kInvalidModel,
                  "pose_covariance.orientation_variance[1] = -1, expected a finite variance >= 0");
  EXPECT_REJECTED(LoadMutated(set({0.1f, std::nanf(""), 0.3f}, {0, 0, 0}, 10)), StatusCode::kInvalidModel,
                  "pose_covariance.position_variance[1] = nan");
  EXPECT_REJECTED(LoadMutated(set({0.1f, 0.2f, 0.3f}, {0, 0, 0}, 0)), StatusCode::kInvalidModel,
                  "pose_covariance.held_out_frames = 0, expected at least 1");
}

TEST(ModelVerifier, ChecksTheResampleFilterAndItsFormat) {
  // The generated model is format 3 with the default (bilinear) rule; formats 1 and 2 read it the
  // same (the file CRC is checked whenever it is present).
  const auto original = Unpack(LstmModel());
  EXPECT_EQ(original->format_version, 3u);
  EXPECT_EQ(original->input->resample, fb::ResampleFilter::BILINEAR);
  EXPECT_TRUE(LoadMutated([](fb::ModelT& m) { m.format_version = 2; }).ok());
  EXPECT_TRUE(LoadMutated([](fb::ModelT& m) { m.format_version = 1; }).ok());
  EXPECT_TRUE(LoadMutated([](fb::ModelT& m) {
                m.format_version = 2;
                m.input->resample = fb::ResampleFilter::AREA_WHEN_REDUCING;
              }).ok());
  // A format-1 runtime would ignore the field and resize bilinearly.
  EXPECT_REJECTED(LoadMutated([](fb::ModelT& m) {
                    m.format_version = 1;
                    m.input->resample = fb::ResampleFilter::AREA_WHEN_REDUCING;
                  }),
                  StatusCode::kInvalidModel, "resample AREA_WHEN_REDUCING needs format_version 2, the file says 1");
  EXPECT_REJECTED(LoadMutated([](fb::ModelT& m) {
                    m.format_version = 2;
                    m.input->resample = static_cast<fb::ResampleFilter>(2);
                  }),
                  StatusCode::kInvalidModel, "unknown resample filter 2");
}

TEST(ModelVerifier, TheInputTransformFollowsTheResampleFilter) {
  EXPECT_EQ(ModelInputTransform(LoadedModel(LstmModel()).model).resample, ResampleFilter::kBilinear);
  auto area = Unpack(LstmModel());
  area->format_version = 2;
  area->input->resample = fb::ResampleFilter::AREA_WHEN_REDUCING;
  const LoadedModel loaded(model_file::Serialize(*area));
  EXPECT_EQ(ModelInputTransform(loaded.model).resample, ResampleFilter::kAreaWhenReducing);
}

}  // namespace
}  // namespace kestrel
