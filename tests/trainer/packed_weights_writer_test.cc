// The host writer of packed weight copies against the runtime's verifier hook: what
// AttachPackedWeights stores is what VerifyPackedWeights accepts, byte for byte.
#include <gtest/gtest.h>

#include <cstdint>
#include <cstring>
#include <memory>
#include <random>
#include <stdexcept>
#include <vector>

#include "kestrel/kernels/packed_layout.h"
#include "kestrel/packed_weights.h"
#include "trainer/model_file/packed_weights_writer.h"

namespace kestrel::model_file {
namespace {

int AddConstant(fb::ModelT& m, const std::vector<int32_t>& shape, fb::ElementType type, std::mt19937& rng) {
  size_t n = 1;
  for (const int32_t d : shape) n *= size_t(d);
  auto buffer = std::make_unique<fb::BufferT>();
  std::uniform_int_distribution<int> value(-127, 127);
  for (size_t i = 0; i < n; ++i) buffer->data.push_back(static_cast<uint8_t>(value(rng)));
  m.buffers.push_back(std::move(buffer));
  auto t = std::make_unique<fb::TensorT>();
  t->name = "w" + std::to_string(m.tensors.size());
  t->type = type;
  t->shape = shape;
  t->buffer = static_cast<uint32_t>(m.buffers.size() - 1);
  m.tensors.push_back(std::move(t));
  return static_cast<int>(m.tensors.size() - 1);
}

TEST(PackedWeightsWriterTest, WhatItWritesTheVerifierAccepts) {
  std::mt19937 rng(801);
  fb::ModelT m;
  m.buffers.push_back(std::make_unique<fb::BufferT>());
  const int conv = AddConstant(m, {64, 7, 7, 3}, fb::ElementType::INT8, rng);
  const int fc = AddConstant(m, {2048, 1024}, fb::ElementType::INT8, rng);
  AttachPackedWeights(m, conv);
  AttachPackedWeights(m, fc);
  EXPECT_EQ(m.tensors[size_t(conv)]->packing, fb::WeightPacking::BLOCKED_16X4);
  EXPECT_EQ(m.tensors[size_t(fc)]->packed_buffer, 4u);

  flatbuffers::FlatBufferBuilder builder;
  builder.Finish(fb::Model::Pack(builder, &m), "KSTL");
  flatbuffers::Verifier verifier(builder.GetBufferPointer(), builder.GetSize());
  ASSERT_TRUE(fb::VerifyModelBuffer(verifier));
  const fb::Model& model = *fb::GetModel(builder.GetBufferPointer());
  for (const int t : {conv, fc}) {
    const Status status = VerifyPackedWeights(model, t);
    EXPECT_TRUE(status.ok()) << status.message();
    kernels::WeightShape shape;
    ASSERT_TRUE(PackedWeightShape(*model.tensors()->Get(uint32_t(t)), &shape));
    kernels::PackedLayout layout;
    ASSERT_TRUE(kernels::PackedLayoutOf(shape, &layout));
    std::vector<uint8_t> expected(static_cast<size_t>(layout.total_bytes));
    kernels::PackWeights(reinterpret_cast<const int8_t*>(m.buffers[m.tensors[size_t(t)]->buffer]->data.data()), shape,
                         expected.data());
    EXPECT_EQ(std::memcmp(PackedWeights(model, t), expected.data(), expected.size()), 0);
  }
}

TEST(PackedWeightsWriterTest, RejectsWhatIsNotAWeightTensor) {
  std::mt19937 rng(802);
  fb::ModelT m;
  m.buffers.push_back(std::make_unique<fb::BufferT>());
  const int rank3 = AddConstant(m, {4, 4, 4}, fb::ElementType::INT8, rng);
  const int wide = AddConstant(m, {4, 4}, fb::ElementType::INT32, rng);
  const int activation = AddConstant(m, {1, 8}, fb::ElementType::INT8, rng);
  m.tensors[size_t(activation)]->buffer = 0;
  EXPECT_THROW(AttachPackedWeights(m, rank3), std::invalid_argument);
  EXPECT_THROW(AttachPackedWeights(m, wide), std::invalid_argument);
  EXPECT_THROW(AttachPackedWeights(m, activation), std::invalid_argument);
  EXPECT_THROW(AttachPackedWeights(m, 17), std::invalid_argument);
  EXPECT_EQ(m.buffers.size(), 4u);  // nothing appended
}

}  // namespace
}  // namespace kestrel::model_file
