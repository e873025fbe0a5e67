// copy_channels: a branch into its channel slice of a concat output.
#include <gtest/gtest.h>

#include <cstdint>
#include <vector>

#include "kernel_test_support.h"
#include "kestrel/kernels/reference.h"

namespace kestrel::kernels {
namespace {

using testing::Random;
using testing::StridedTensor;

TEST(CopyChannels, IntoSlicesOfAConcat) {
  Random random(3);
  for (int n = 0; n < 200; ++n) {
    const int32_t h = random.Int(1, 9);
    const int32_t w = random.Int(1, 9);
    const int32_t c = random.Int(1, 17);
    StridedTensor input = testing::RandomLayoutTensor(h, w, c, random);
    StridedTensor output = testing::RandomLayoutTensor(h, w, c, random);
    const std::vector<int8_t> output_before = output.storage();
    ReferenceKernels().copy_channels(input.ConstView(), output.View());
    for (int32_t y = 0; y < h; ++y) {
      for (int32_t x = 0; x < w; ++x) {
        for (int32_t ch = 0; ch < c; ++ch) ASSERT_EQ(output.at(y, x, ch), input.at(y, x, ch));
      }
    }
    ASSERT_EQ(testing::BytesChangedOutsideView(output, output_before), 0u);
  }
}

TEST(CopyChannels, AllBranchesOfAConcat) {
  Random random(4);
  const int32_t h = 5, w = 3;
  const int32_t branch_channels[] = {4, 7, 2, 3};
  const int32_t total = 16;
  StridedTensor concat(h, w, total, total, 0, random);
  std::vector<StridedTensor> branches;
  int32_t offset = 0;
  for (const int32_t c : branch_channels) {
    branches.emplace_back(h, w, c, c, 0, random);
    const ConstInt8View from = branches.back().ConstView();
    ReferenceKernels().copy_channels(from, Int8View{concat.View().data + offset, h, w, c, total});
    offset += c;
  }
  for (int32_t y = 0; y < h; ++y) {
    for (int32_t x = 0; x < w; ++x) {
      int32_t channel = 0;
      for (const StridedTensor& branch : branches) {
        for (int32_t c = 0; c < branch.channels(); ++c) ASSERT_EQ(concat.at(y, x, channel++), branch.at(y, x, c));
      }
    }
  }
}

// A copy onto itself would be an overlapping memcpy, which AddressSanitizer reports.
TEST(CopyChannels, SameMemoryIsANoOp) {
  Random random(5);
  StridedTensor tensor(4, 6, 3, 10, 2, random);
  const std::vector<int8_t> before = tensor.storage();
  ReferenceKernels().copy_channels(tensor.ConstView(), tensor.View());
  EXPECT_EQ(tensor.storage(), before);
}

}  // namespace
}  // namespace kestrel::kernels
