// The file CRC (Model.file_crc32, format 3) and the checks that derive one stored field from
// others: what a damaged byte outside the weights does to a load, how older files load, and that
// no single flipped bit can make a format-3 file pass for an older one.
#include <gtest/gtest.h>

#include <cstring>
#include <memory>
#include <string>
#include <vector>

#include "kestrel/model.h"
#include "kestrel/schema/kestrel_model_generated.h"
#include "model_test_support.h"

namespace kestrel {
namespace {

using model_file::RandomModelHead;
using testing::LoadedModel;

const std::vector<uint8_t>& LstmModel() {
  static const std::vector<uint8_t> bytes = testing::SmallModel(RandomModelHead::kLstm);
  return bytes;
}

std::unique_ptr<fb::ModelT> Unpack(const std::vector<uint8_t>& bytes) {
  return std::unique_ptr<fb::ModelT>(fb::GetModel(bytes.data())->UnPack());
}

Status LoadBytes(const std::vector<uint8_t>& bytes, const LoadOptions& options = LoadOptions()) {
  const model_file::AlignedBytes aligned(bytes);
  Model model;
  return model.Load(aligned.data(), aligned.size(), options);
}

// Byte offset of the first pixel multiplier in `bytes`.
size_t PixelMultiplierOffset(const std::vector<uint8_t>& bytes) {
  const auto* multiplier = fb::GetModel(bytes.data())->input()->pixel_multiplier_q16();
  return size_t(reinterpret_cast<const uint8_t*>(multiplier->data()) - bytes.data());
}

// `bytes` with the bits of `mask` flipped in byte `at`.
std::vector<uint8_t> Flipped(std::vector<uint8_t> bytes, size_t at, uint8_t mask) {
  bytes.at(at) = static_cast<uint8_t>(bytes.at(at) ^ mask);
  return bytes;
}

// Byte offset of the first weight value in `bytes`.
size_t FirstWeightOffset(const std::vector<uint8_t>& bytes) {
  const auto* weights = fb::GetModel(bytes.data())->buffers()->Get(1)->data();
  return size_t(weights->data() - bytes.data());
}

// The same model as a file before format 3: no file CRC.
std::vector<uint8_t> AsFormat(uint32_t version, const std::vector<uint8_t>& bytes) {
  auto model = Unpack(bytes);
  model->format_version = version;
  model->file_crc32.reset();
  return model_file::Serialize(*model);
}

TEST(ModelIntegrity, AFlipOutsideTheWeightsIsACorruptModelAndInsideThemCorruptWeights) {
  const std::vector<uint8_t>& bytes = LstmModel();
  ASSERT_TRUE(LoadBytes(bytes).ok());
  const Status outside = LoadBytes(Flipped(bytes, PixelMultiplierOffset(bytes), 0x10));
  EXPECT_EQ(outside.code(), StatusCode::kCorruptModel) << outside.message();
  EXPECT_NE(std::strstr(outside.message(), "file CRC-32"), nullptr) << outside.message();
  EXPECT_NE(std::strstr(outside.message(), "outside them"), nullptr) << outside.message();
  const Status inside = LoadBytes(Flipped(bytes, FirstWeightOffset(bytes), 0x01));
  EXPECT_EQ(inside.code(), StatusCode::kCorruptWeights) << inside.message();
}

// Every byte of the file with one of its bits flipped (the bit index rotates with the byte): no
// load succeeds. The fw-sim test flips every bit of a file (BitflipTrials.EveryBitOfTheFileIsDetected).
TEST(ModelIntegrity, NoSingleFlipOfAFormat3FileLoads) {
  std::vector<uint8_t> bytes = LstmModel();
  int loaded = 0;
  for (size_t at = 0; at < bytes.size(); ++at) {
    const uint8_t mask = static_cast<uint8_t>(1u << (at % 8));
    bytes[at] ^= mask;
    const Status status = LoadBytes(bytes);
    if (status.ok()) {
      ++loaded;
      ADD_FAILURE() << "a flip of bit " << (at % 8) << " of byte " << at << " loads";
    }
    bytes[at] ^= mask;
  }
  EXPECT_EQ(loaded, 0);
}

TEST(ModelIntegrity, AFormat3FileWithoutItsFileCrcIsRefused) {
  auto model = Unpack(LstmModel());
  model->file_crc32.reset();
  const Status status = LoadBytes(model_file::Serialize(*model));
  EXPECT_EQ(status.code(), StatusCode::kCorruptModel) << status.message();
  EXPECT_NE(std::strstr(status.message(), "format_version 3 requires file_crc32"), nullptr) << status.message();
}

// A file CRC that is present is checked, whatever the version says: a flipped version bit that
// makes a format-3 file look older still meets its CRC.
TEST(ModelIntegrity, APresentFileCrcIsCheckedWhateverTheVersion) {
  for (const uint32_t version : {1u, 2u}) {
    auto model = Unpack(LstmModel());
    model->format_version = version;
    const std::vector<uint8_t> bytes = model_file::Serialize(*model);  // sealed: file_crc32 has a value
    ASSERT_TRUE(LoadBytes(bytes).ok()) << version;
    EXPECT_EQ(LoadBytes(Flipped(bytes, PixelMultiplierOffset(bytes), 0x01)).code(), StatusCode::kCorruptModel)
        << version;
  }
}

// Files before format 3 load with their weights checked only, and say so; a flip outside their
// weights is caught only when it breaks a rule of the verifier (docs/reliability.md).
TEST(ModelIntegrity, OlderFilesLoadWithTheirWeightsCheckedOnly) {
  for (const uint32_t version : {1u, 2u}) {
    const std::vector<uint8_t> old = AsFormat(version, LstmModel());
    const LoadedModel loaded(old);
    ASSERT_TRUE(loaded.model.loaded());
    EXPECT_EQ(loaded.model.integrity_coverage(), IntegrityCoverage::kWeightsOnly);
    uint32_t crc = 0;
    EXPECT_FALSE(loaded.model.ComputeFileCrc(&crc));
    EXPECT_STREQ(IntegrityCoverageName(loaded.model.integrity_coverage()), "weights only");
  }
  const LoadedModel current(LstmModel());
  EXPECT_EQ(current.model.integrity_coverage(), IntegrityCoverage::kWholeFile);
  EXPECT_STREQ(IntegrityCoverageName(IntegrityCoverage::kWholeFile), "whole file");
}

TEST(ModelIntegrity, TheFileCheckCanBeTurnedOffForToolsAndFuzzers) {
  // Within the verifier's tolerance of the derived value.
  const std::vector<uint8_t> bytes = Flipped(LstmModel(), PixelMultiplierOffset(LstmModel()), 0x01);
  LoadOptions no_file_crc;
  no_file_crc.check_file_crc = false;
  EXPECT_TRUE(LoadBytes(bytes, no_file_crc).ok());
  auto model = Unpack(LstmModel());
  model->file_crc32.reset();
  EXPECT_TRUE(LoadBytes(model_file::Serialize(*model), no_file_crc).ok());
}

TEST(ModelIntegrity, ThePixelTransformMustFollowFromTheMeanStdAndInputQuantization) {
  for (const bool offset : {false, true}) {
    for (const int32_t change : {1, -1, 2, 1000}) {
      auto model = Unpack(LstmModel());
      std::vector<int32_t>& values = offset ? model->input->pixel_offset_q16 : model->input->pixel_multiplier_q16;
      values.at(1) += change;
      const Status status = LoadBytes(model_file::Serialize(*model));
      if (change == 1 || change == -1) {
        EXPECT_TRUE(status.ok()) << status.message();  // a host's rounding of the double it derives
        continue;
      }
      EXPECT_EQ(status.code(), StatusCode::kInvalidModel) << status.message();
      const std::string expected = std::string(offset ? "pixel_offset_q16" : "pixel_multiplier_q16") + "[1] = ";
      EXPECT_NE(std::strstr(status.message(), expected.c_str()), nullptr) << status.message();
    }
  }
  // Without a mean and std in the file there is nothing to derive the transform from.
  auto model = Unpack(LstmModel());
  model->input->mean.clear();
  model->input->std.clear();
  model->input->pixel_multiplier_q16.at(0) += 1000;
  EXPECT_TRUE(LoadBytes(model_file::Serialize(*model)).ok());
}

}  // namespace
}  // namespace kestrel
