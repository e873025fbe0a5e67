// The BLOCKED_16X4 layout against its definition in packed_layout.h (written out again here), the
// packed copy's check (every corrupted byte found, no allocation needed), the model-level
// verifier hook on FlatBuffers models, and kernel table selection.
#include <gtest/gtest.h>

#include <cstdint>
#include <cstring>
#include <string>
#include <vector>

#include "kernel_test_support.h"
#include "kestrel/kernels/packed_layout.h"
#include "kestrel/kernels/reference.h"
#include "kestrel/kernels/select.h"
#include "kestrel/packed_weights.h"
#include "kestrel/schema/kestrel_model_generated.h"

namespace kestrel::kernels {
namespace {

using testing::Random;

std::vector<uint8_t> Pack(const std::vector<int8_t>& canonical, const WeightShape& shape) {
  PackedLayout layout;
  EXPECT_TRUE(PackedLayoutOf(shape, &layout));
  std::vector<uint8_t> packed(static_cast<size_t>(layout.total_bytes), 0xEE);
  PackWeights(canonical.data(), shape, packed.data());
  return packed;
}

TEST(PackedLayoutTest, SizesOfTheStemAndA3x3Layer) {
  PackedLayout l;
  ASSERT_TRUE(PackedLayoutOf(WeightShape{64, 7, 7, 3}, &l));
  EXPECT_EQ(l.row_depth, 24);  // 7 taps x 3 channels = 21, padded to 24
  EXPECT_EQ(l.depth, 168);
  EXPECT_EQ(l.groups, 42);
  EXPECT_EQ(l.block_groups, 44);
  EXPECT_EQ(l.blocks, 4);
  EXPECT_EQ(l.block_bytes, 44 * 64);
  EXPECT_EQ(l.sums_offset, 4 * 44 * 64);
  EXPECT_EQ(l.total_bytes, 4 * 44 * 64 + 64 * 4);
  ASSERT_TRUE(PackedLayoutOf(WeightShape{208, 3, 3, 96}, &l));
  EXPECT_EQ(l.row_depth, 288);
  EXPECT_EQ(l.groups, 216);
  EXPECT_EQ(l.block_groups, 216);
  EXPECT_EQ(l.blocks, 13);
  ASSERT_TRUE(PackedLayoutOf(WeightShape{3, 1, 1, 1}, &l));  // an FC of one input
  EXPECT_EQ(l.total_bytes, 4 * 64 + 64);
}

TEST(PackedLayoutTest, RejectsEmptyAndHugeShapes) {
  PackedLayout l;
  EXPECT_FALSE(PackedLayoutOf(WeightShape{0, 3, 3, 8}, &l));
  EXPECT_FALSE(PackedLayoutOf(WeightShape{8, 3, -1, 8}, &l));
  EXPECT_FALSE(PackedLayoutOf(WeightShape{INT32_MAX, 1, 1, INT32_MAX}, &l));
  EXPECT_FALSE(PackedLayoutOf(WeightShape{1 << 20, 1, 1, 1 << 12}, &l));  // 4 GiB
}

// Every byte against the definition: byte ((b * G4 + g) * 16 + lane) * 4 + j is
// filter[16 b + lane][k / R][(k % R) / I][(k % R) % I] for k = 4 g + j when that is a real value.
TEST(PackedLayoutTest, EveryByteFollowsTheDefinition) {
  Random random(701);
  for (int i = 0; i < 60; ++i) {
    const WeightShape s{random.Int(1, 40), random.Int(1, 5), random.Int(1, 5), random.Int(1, 30)};
    const std::vector<int8_t> w =
        random.Int8s(size_t(s.out_channels * s.kernel_h * s.kernel_w * s.in_channels), -127, 127);
    const std::vector<uint8_t> packed = Pack(w, s);
    const int64_t row_values = int64_t{s.kernel_w} * s.in_channels;
    const int64_t r_depth = (row_values + 3) / 4 * 4;
    const int64_t groups = r_depth * s.kernel_h / 4;
    const int64_t block_groups = (groups + 3) / 4 * 4;
    const int64_t blocks = (s.out_channels + 15) / 16;
    ASSERT_EQ(packed.size(), size_t(blocks * block_groups * 64 + blocks * 64));
    for (int64_t b = 0; b < blocks; ++b) {
      for (int64_t g = 0; g < block_groups; ++g) {
        for (int64_t lane = 0; lane < 16; ++lane) {
          for (int64_t j = 0; j < 4; ++j) {
            const int64_t o = 16 * b + lane, k = 4 * g + j, ky = k / r_depth, r = k % r_depth;
            int8_t expected = 0;
            if (o < s.out_channels && g < groups && r < row_values) {
              const int64_t kx = r / s.in_channels, c = r % s.in_channels;
              expected = w[size_t(((o * s.kernel_h + ky) * s.kernel_w + kx) * s.in_channels + c)];
            }
            const size_t at = size_t(((b * block_groups + g) * 16 + lane) * 4 + j);
            ASSERT_EQ(static_cast<int8_t>(packed[at]), expected) << "byte " << at;
          }
        }
      }
    }
    for (int64_t o = 0; o < blocks * 16; ++o) {
      int32_t sum = 0;
      for (int64_t k = 0; o < s.out_channels && k < row_values * s.kernel_h; ++k)
        sum += w[size_t(o * row_values * s.kernel_h + k)];
      int32_t stored;
      std::memcpy(&stored, packed.data() + blocks * block_groups * 64 + 4 * o, 4);
      ASSERT_EQ(stored, sum) << "channel " << o;
    }
  }
}

TEST(PackedLayoutTest, CheckFindsEveryCorruptedByte) {
  Random random(702);
  const WeightShape s{21, 3, 3, 5};
  const std::vector<int8_t> w = random.Int8s(21 * 9 * 5, -127, 127);
  const std::vector<uint8_t> packed = Pack(w, s);
  EXPECT_TRUE(CheckPackedWeights(w.data(), s, packed.data(), packed.size()).ok());
  for (size_t at = 0; at < packed.size(); ++at) {  // weights, zero padding and sums alike
    std::vector<uint8_t> bad = packed;
    bad[at] = static_cast<uint8_t>(bad[at] ^ (1u << random.Int(0, 7)));
    const Status status = CheckPackedWeights(w.data(), s, bad.data(), bad.size());
    ASSERT_FALSE(status.ok()) << "byte " << at;
    ASSERT_EQ(status.code(), StatusCode::kInvalidModel);
  }
  const Status short_status = CheckPackedWeights(w.data(), s, packed.data(), packed.size() - 1);
  EXPECT_FALSE(short_status.ok());
  EXPECT_NE(std::string(short_status.message()).find("needs"), std::string::npos) << short_status.message();
}

// A model with one filter tensor (buffer 1) and, when `packed`, its packed copy (buffer 2).
std::vector<uint8_t> FilterModel(const std::vector<int8_t>& w, const std::vector<int32_t>& shape, bool packed,
                                 void (*edit)(fb::ModelT&) = nullptr) {
  fb::ModelT m;
  m.buffers.push_back(std::make_unique<fb::BufferT>());
  auto canonical = std::make_unique<fb::BufferT>();
  canonical->data.assign(reinterpret_cast<const uint8_t*>(w.data()),
                         reinterpret_cast<const uint8_t*>(w.data()) + w.size());
  m.buffers.push_back(std::move(canonical));
  auto t = std::make_unique<fb::TensorT>();
  t->name = "conv.weight";
  t->type = fb::ElementType::INT8;
  t->shape = shape;
  t->buffer = 1;
  if (packed) {
    WeightShape s =
        shape.size() == 4 ? WeightShape{shape[0], shape[1], shape[2], shape[3]} : WeightShape{shape[0], 1, 1, shape[1]};
    auto copy = std::make_unique<fb::BufferT>();
    copy->data = Pack(w, s);
    m.buffers.push_back(std::move(copy));
    t->packing = fb::WeightPacking::BLOCKED_16X4;
    t->packed_buffer = 2;
  }
  m.tensors.push_back(std::move(t));
  if (edit != nullptr) edit(m);
  flatbuffers::FlatBufferBuilder builder;
  builder.Finish(fb::Model::Pack(builder, &m), "KSTL");
  return std::vector<uint8_t>(builder.GetBufferPointer(), builder.GetBufferPointer() + builder.GetSize());
}

const fb::Model& AsModel(const std::vector<uint8_t>& bytes) {
  flatbuffers::Verifier verifier(bytes.data(), bytes.size());
  EXPECT_TRUE(fb::VerifyModelBuffer(verifier));
  return *fb::GetModel(bytes.data());
}

TEST(PackedWeightsTest, VerifierAcceptsPackedAndUnpackedTensors) {
  Random random(703);
  const std::vector<int8_t> w = random.Int8s(24 * 3 * 3 * 7, -127, 127);
  const std::vector<uint8_t> plain = FilterModel(w, {24, 3, 3, 7}, false);
  EXPECT_TRUE(VerifyPackedWeights(AsModel(plain), 0).ok());
  EXPECT_EQ(PackedWeights(AsModel(plain), 0), nullptr);

  const std::vector<uint8_t> packed = FilterModel(w, {24, 3, 3, 7}, true);
  const Status status = VerifyPackedWeights(AsModel(packed), 0);
  EXPECT_TRUE(status.ok()) << status.message();
  const uint8_t* data = PackedWeights(AsModel(packed), 0);
  ASSERT_NE(data, nullptr);
  EXPECT_EQ(std::memcmp(data, Pack(w, WeightShape{24, 3, 3, 7}).data(), 4), 0);

  const std::vector<int8_t> fc = random.Int8s(10 * 33, -127, 127);  // an FC matrix [O, K]
  EXPECT_TRUE(VerifyPackedWeights(AsModel(FilterModel(fc, {10, 33}, true)), 0).ok());
}

TEST(PackedWeightsTest, VerifierRejectsBrokenCopies) {
  Random random(704);
  const std::vector<int8_t> w = random.Int8s(16 * 2 * 2 * 4, -127, 127);
  struct Case {
    const char* what;
    void (*edit)(fb::ModelT&);
    const char* message;
  };
  const Case cases[] = {
      {"a flipped weight", [](fb::ModelT& m) { m.buffers[2]->data[5] ^= 1; }, "packed weight byte 5"},
      {"a flipped sum", [](fb::ModelT& m) { m.buffers[2]->data.back() ^= 1; }, "channel sum 15"},
      {"a short copy", [](fb::ModelT& m) { m.buffers[2]->data.pop_back(); }, "needs"},
      {"buffer out of range", [](fb::ModelT& m) { m.tensors[0]->packed_buffer = 9; }, "not a buffer"},
      {"buffer 0", [](fb::ModelT& m) { m.tensors[0]->packed_buffer = 0; }, "not a buffer"},
      {"packed_buffer without packing", [](fb::ModelT& m) { m.tensors[0]->packing = fb::WeightPacking::NONE; },
       "packing is NONE"},
      {"not int8", [](fb::ModelT& m) { m.tensors[0]->type = fb::ElementType::INT32; }, "int8"},
      {"rank 3",
       [](fb::ModelT& m) {
         m.tensors[0]->shape = {16, 4, 4};
       },
       "rank 4"},
      {"no canonical copy", [](fb::ModelT& m) { m.tensors[0]->buffer = 0; }, "int8"},
  };
  for (const Case& c : cases) {
    const std::vector<uint8_t> bytes = FilterModel(w, {16, 2, 2, 4}, true, c.edit);
    const Status status = VerifyPackedWeights(AsModel(bytes), 0);
    ASSERT_FALSE(status.ok()) << c.what;
    EXPECT_EQ(status.code(), StatusCode::kInvalidModel) << c.what;
    EXPECT_NE(std::string(status.message()).find(c.message), std::string::npos) << c.what << ": " << status.message();
    EXPECT_NE(std::string(status.message()).find("conv.weight"), std::string::npos) << status.message();
  }
}

// kLayoutOnly (loading without the CRC check) lets a flipped byte through but never a copy of
// the wrong size, which the kernels would read past.
TEST(PackedWeightsTest, LayoutOnlyCheckSkipsTheBytesButNotTheSize) {
  Random random(706);
  const std::vector<int8_t> w = random.Int8s(16 * 2 * 2 * 4, -127, 127);
  const std::vector<uint8_t> flipped =
      FilterModel(w, {16, 2, 2, 4}, true, [](fb::ModelT& m) { m.buffers[2]->data[5] ^= 1; });
  EXPECT_FALSE(VerifyPackedWeights(AsModel(flipped), 0).ok());
  EXPECT_TRUE(VerifyPackedWeights(AsModel(flipped), 0, PackedWeightsCheck::kLayoutOnly).ok());
  const std::vector<uint8_t> short_copy =
      FilterModel(w, {16, 2, 2, 4}, true, [](fb::ModelT& m) { m.buffers[2]->data.pop_back(); });
  const Status status = VerifyPackedWeights(AsModel(short_copy), 0, PackedWeightsCheck::kLayoutOnly);
  ASSERT_FALSE(status.ok());
  EXPECT_NE(std::string(status.message()).find("not the BLOCKED_16X4 layout"), std::string::npos) << status.message();
}

// Nor channel sums no K int8 weights give: the kernels' (z + d) * sum[o] overflowed int32 on one
// (undefined behaviour found by the model fuzz target: a model whose packed_buffer index had
// moved to another buffer, loaded without the CRC checks).
TEST(PackedWeightsTest, LayoutOnlyCheckBoundsTheChannelSums) {
  Random random(707);
  const std::vector<int8_t> w = random.Int8s(16 * 2 * 2 * 4, -127, 127);
  for (const int32_t sum : {128 * 16 + 1, -128 * 16 - 1, 134217769}) {
    static int32_t g_sum;
    g_sum = sum;
    const std::vector<uint8_t> bytes = FilterModel(w, {16, 2, 2, 4}, true, [](fb::ModelT& m) {
      std::vector<uint8_t>& data = m.buffers[2]->data;
      for (int i = 0; i < 4; ++i) data[data.size() - 64 + i] = static_cast<uint8_t>(uint32_t(g_sum) >> (8 * i));
    });
    const Status status = VerifyPackedWeights(AsModel(bytes), 0, PackedWeightsCheck::kLayoutOnly);
    ASSERT_FALSE(status.ok()) << sum;
    EXPECT_NE(std::string(status.message()).find("channel sum 0 is " + std::to_string(sum) + ", outside the +-2048"),
              std::string::npos)
        << status.message();
  }
  // The largest sums 16 weights give pass (the bytes are not compared).
  const std::vector<uint8_t> most = FilterModel(w, {16, 2, 2, 4}, true, [](fb::ModelT& m) {
    std::vector<uint8_t>& data = m.buffers[2]->data;
    const int32_t sums[2] = {-128 * 16, 128 * 16};
    for (int c = 0; c < 2; ++c) {
      for (int i = 0; i < 4; ++i)
        data[data.size() - 64 + 4 * c + i] = static_cast<uint8_t>(uint32_t(sums[c]) >> (8 * i));
    }
  });
  EXPECT_TRUE(VerifyPackedWeights(AsModel(most), 0, PackedWeightsCheck::kLayoutOnly).ok());
}

// A newer file may carry a layout this runtime does not know: the copy is ignored, the model
// still loads, and the reference kernel runs for that operator.
TEST(PackedWeightsTest, UnknownPackingIsIgnored) {
  Random random(705);
  const std::vector<int8_t> w = random.Int8s(16 * 4, -127, 127);
  const std::vector<uint8_t> bytes =
      FilterModel(w, {16, 4}, true, [](fb::ModelT& m) { m.tensors[0]->packing = static_cast<fb::WeightPacking>(7); });
  EXPECT_TRUE(VerifyPackedWeights(AsModel(bytes), 0).ok());
  EXPECT_EQ(PackedWeights(AsModel(bytes), 0), nullptr);
}

TEST(KernelSelectTest, NamesAndAvailability) {
  for (const KernelChoice c : {KernelChoice::kAuto, KernelChoice::kReference, KernelChoice::kAvx2,
                               KernelChoice::kAvx512Vnni, KernelChoice::kNeon, KernelChoice::kNeonDot}) {
    const char* name = KernelChoiceName(c);
    ASSERT_NE(name, nullptr);
    KernelChoice parsed;
    ASSERT_TRUE(ParseKernelChoice(name, &parsed));
    EXPECT_EQ(parsed, c);
    const KernelTable* table = nullptr;
    const Status status = SelectKernels(c, &table);
    EXPECT_EQ(status.ok(), KernelChoiceAvailable(c)) << name;
    if (status.ok()) {
      ASSERT_NE(table, nullptr);
      if (c != KernelChoice::kAuto) {
        EXPECT_STREQ(table->name, c == KernelChoice::kReference ? "reference" : name);
      }
    } else {
      EXPECT_EQ(status.code(), StatusCode::kUnsupported);
      EXPECT_EQ(table, nullptr);
      EXPECT_NE(std::string(status.message()).find(name), std::string::npos) << status.message();
    }
  }
  KernelChoice unused;
  EXPECT_FALSE(ParseKernelChoice("sse2", &unused));
  const KernelTable* reference = nullptr;
  ASSERT_TRUE(SelectKernels(KernelChoice::kReference, &reference).ok());
  EXPECT_EQ(reference, &ReferenceKernels());
#if defined(__x86_64__)
  EXPECT_FALSE(KernelChoiceAvailable(KernelChoice::kNeon));
#elif defined(__aarch64__)
  EXPECT_TRUE(KernelChoiceAvailable(KernelChoice::kNeon));
  EXPECT_FALSE(KernelChoiceAvailable(KernelChoice::kAvx2));
#endif
}

}  // namespace
}  // namespace kestrel::kernels
