// Model::Reverify: Load's checks again on the loaded bytes, for memory faults after the load
// (firmware-sim's periodic weight check).
#include <gtest/gtest.h>

#include <random>
#include <vector>

#include "kestrel/model.h"
#include "kestrel/schema/kestrel_model_generated.h"
#include "model_test_support.h"

namespace kestrel {
namespace {

using model_file::RandomModelHead;
using testing::LoadedModel;
using testing::SmallModel;

TEST(ModelReverify, PassesOnTheLoadedBytes) {
  LoadedModel loaded(SmallModel(RandomModelHead::kLstm));
  EXPECT_TRUE(loaded.model.Reverify().ok());
  Model unloaded;
  EXPECT_EQ(unloaded.Reverify().code(), StatusCode::kInvalidArgument);
}

TEST(ModelReverify, CatchesEveryWeightBitFlippedAfterLoad) {
  LoadedModel loaded(SmallModel(RandomModelHead::kLstm));
  uint8_t* bytes = loaded.bytes.data();
  // Every bit of the first and the last weight buffer.
  const auto& buffers = *loaded.model.fb().buffers();
  for (const uint32_t index : {1u, buffers.size() - 1}) {
    const auto* data = buffers.Get(index)->data();
    ASSERT_NE(data, nullptr);
    const size_t begin = static_cast<size_t>(data->data() - bytes);
    for (size_t byte = begin; byte < begin + data->size(); ++byte) {
      for (int bit = 0; bit < 8; ++bit) {
        bytes[byte] ^= static_cast<uint8_t>(1u << bit);
        ASSERT_EQ(loaded.model.Reverify().code(), StatusCode::kCorruptWeights) << byte << ":" << bit;
        bytes[byte] ^= static_cast<uint8_t>(1u << bit);
      }
    }
  }
  EXPECT_TRUE(loaded.model.Reverify().ok());
}

// Damage anywhere after the load gives a Status, never a crash or an out-of-bounds read (the
// suite runs under ASan + UBSan); damage to the root offset is caught as structure.
TEST(ModelReverify, SurvivesDamageAnywhere) {
  LoadedModel loaded(SmallModel(RandomModelHead::kFullyConnected));
  uint8_t* bytes = loaded.bytes.data();
  const size_t size = loaded.bytes.size();
  bytes[1] ^= 0x40;  // the root table's offset
  EXPECT_EQ(loaded.model.Reverify().code(), StatusCode::kInvalidModel);
  bytes[1] ^= 0x40;
  std::mt19937 random(17);
  std::uniform_int_distribution<size_t> position(0, size - 1);
  std::uniform_int_distribution<int> value(1, 255);
  int errors = 0;
  for (int trial = 0; trial < 2000; ++trial) {
    const size_t at = position(random);
    const uint8_t change = static_cast<uint8_t>(value(random));
    bytes[at] ^= change;
    errors += loaded.model.Reverify().ok() ? 0 : 1;
    bytes[at] ^= change;
  }
  EXPECT_GT(errors, 1000);
  EXPECT_TRUE(loaded.model.Reverify().ok());
}

}  // namespace
}  // namespace kestrel
