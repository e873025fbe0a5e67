// Every optimised kernel table this machine can run (AVX2, AVX-512 VNNI here; NEON and NEON
// dot-product under qemu-aarch64 in the cross build) against the reference table, bit for bit:
// random shapes (odd sizes, channel counts that are not multiples of 4, 8 or 16, strides,
// paddings, depths beyond one panel chunk, concat-slice views), extreme values, requantization
// corners, and every thread count giving the single-threaded bytes. The whole output storage is
// compared, so a write outside the view is caught too.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <string>
#include <vector>

#include "kernel_test_support.h"
#include "kestrel/kernels/packed_layout.h"
#include "kestrel/kernels/reference.h"
#include "kestrel/kernels/requantize.h"
#include "kestrel/kernels/select.h"
#include "kestrel/output_shapes.h"
#include "tools/host/kernel_workspace.h"
#include "tools/host/thread_pool.h"

namespace kestrel::kernels {
namespace {

using testing::Random;
using testing::RequantData;
using testing::StridedTensor;

const KernelChoice kIsaChoices[] = {KernelChoice::kAvx2, KernelChoice::kAvx512Vnni, KernelChoice::kNeon,
                                    KernelChoice::kNeonDot};

// The optimised tables this machine runs.
std::vector<const KernelTable*> OptimizedTables() {
  std::vector<const KernelTable*> tables;
  for (const KernelChoice choice : kIsaChoices) {
    const KernelTable* table = nullptr;
    if (SelectKernels(choice, &table).ok()) tables.push_back(table);
  }
  return tables;
}

TEST(OptimizedKernelsTest, SomeTableRunsOnThisMachine) {
  const std::vector<const KernelTable*> tables = OptimizedTables();
  std::string names;
  for (const KernelTable* t : tables) names += std::string(" ") + t->name;
  std::printf("optimised tables on this machine:%s\n", names.c_str());
#if defined(__x86_64__) || defined(__aarch64__)
  EXPECT_FALSE(tables.empty()) << "an x86-64 or AArch64 build should run at least one optimised table";
#endif
}

std::vector<uint8_t> Pack(const std::vector<int8_t>& canonical, const WeightShape& shape) {
  PackedLayout layout;
  EXPECT_TRUE(PackedLayoutOf(shape, &layout));
  std::vector<uint8_t> packed(static_cast<size_t>(layout.total_bytes));
  PackWeights(canonical.data(), shape, packed.data());
  return packed;
}

// Requantization parameters for `channels` outputs of accumulators of roughly `acc_std`:
// normally multipliers that put the result in the int8 range, sometimes left shifts, and in
// `corner` mode anything the kernel contract allows (any int32 multiplier, shifts -31..31).
RequantData MakeRequant(Random& random, int32_t channels, double acc_std, bool corner, bool int32_output) {
  RequantData r;
  const bool per_channel = random.Chance(0.7);
  for (int32_t o = 0; o < (per_channel ? channels : 1); ++o) {
    if (corner) {
      const int32_t pick = random.Int(0, 5);
      r.multiplier.push_back(pick == 0 ? INT32_MIN : (pick == 1 ? INT32_MAX : random.Int(INT32_MIN, INT32_MAX)));
      r.shift.push_back(random.Int(kMinRequantShift, kMaxRequantShift));
    } else {
      const double target = random.Chance(0.1) ? random.Real(1.0, 40.0) : random.Real(20.0, 90.0);
      const testing::QuantizedMultiplier q = testing::QuantizeMultiplier(target / acc_std);
      r.multiplier.push_back(q.multiplier);
      r.shift.push_back(q.shift);
    }
  }
  if (int32_output) {
    r.output_zero_point = 0;
    r.output_min = INT32_MIN;
    r.output_max = INT32_MAX;
  } else {
    const int32_t pick = random.Int(0, 4);
    r.output_zero_point = pick == 0 ? -128 : (pick == 1 ? 127 : random.Int(-30, 30));
    r.output_min = random.Chance(0.3) ? r.output_zero_point : -128;  // ReLU
    r.output_max = 127;
  }
  return r;
}

// How the input and weights are drawn.
enum class Values { kRandom, kMinInput, kMaxInput, kMaxWeights, kSparse };

Values RandomValues(Random& random) {
  const int32_t pick = random.Int(0, 9);
  if (pick < 5) return Values::kRandom;
  return static_cast<Values>(pick - 4);
}

void FillValues(Values values, Random& random, StridedTensor& input, std::vector<int8_t>& weights) {
  for (int32_t y = 0; y < input.height(); ++y) {
    for (int32_t x = 0; x < input.width(); ++x) {
      for (int32_t c = 0; c < input.channels(); ++c) {
        int8_t& v = input.at(y, x, c);
        if (values == Values::kMinInput) v = -128;
        if (values == Values::kMaxInput) v = 127;
        if (values == Values::kSparse && random.Chance(0.8)) v = 0;
      }
    }
  }
  for (int8_t& w : weights) {
    if (values == Values::kMaxWeights || values == Values::kMinInput || values == Values::kMaxInput) {
      w = random.Chance(0.5) ? 127 : -127;
    }
    if (values == Values::kSparse && random.Chance(0.8)) w = 0;
  }
}

struct ConvShape {
  int32_t in_h, in_w, in_c, out_c, kernel_h, kernel_w, stride_h, stride_w, pad_top, pad_bottom, pad_left, pad_right;
};

std::string Describe(const ConvShape& s) {
  char text[200];
  std::snprintf(text, sizeof(text), "in %dx%dx%d, out_c %d, kernel %dx%d, stride %dx%d, pad t%d b%d l%d r%d", s.in_h,
                s.in_w, s.in_c, s.out_c, s.kernel_h, s.kernel_w, s.stride_h, s.stride_w, s.pad_top, s.pad_bottom,
                s.pad_left, s.pad_right);
  return text;
}

// The first storage index where two outputs differ, or -1.
int64_t FirstDifference(const std::vector<int8_t>& a, const std::vector<int8_t>& b) {
  if (a.size() != b.size()) return 0;
  for (size_t i = 0; i < a.size(); ++i) {
    if (a[i] != b[i]) return static_cast<int64_t>(i);
  }
  return -1;
}

// Runs the reference and every optimised table (with and without threads) on one conv case.
void CheckConv(const ConvShape& s, Random& random, bool corner_requant, host::ThreadPool* pool) {
  SCOPED_TRACE(Describe(s));
  const auto out_h = static_cast<int32_t>(ConvOutputSize(s.in_h, s.kernel_h, s.stride_h, s.pad_top, s.pad_bottom));
  const auto out_w = static_cast<int32_t>(ConvOutputSize(s.in_w, s.kernel_w, s.stride_w, s.pad_left, s.pad_right));
  ASSERT_GE(out_h, 1);
  ASSERT_GE(out_w, 1);
  StridedTensor input = testing::RandomLayoutTensor(s.in_h, s.in_w, s.in_c, random);
  std::vector<int8_t> filter =
      random.Int8s(size_t(s.out_c) * size_t(s.kernel_h) * size_t(s.kernel_w) * size_t(s.in_c), -127, 127);
  const Values values = RandomValues(random);
  FillValues(values, random, input, filter);
  const int32_t depth = s.kernel_h * s.kernel_w * s.in_c;
  const double acc_std = std::sqrt(double(depth)) * 74.0 * 73.0;
  // |bias| + depth * 255 * 128 < 2^31 (reference.h), up to the bound in corner mode.
  const int32_t bias_bound = corner_requant ? INT32_MAX - depth * 255 * 128 : int32_t(acc_std);
  const std::vector<int32_t> bias = random.Int32s(size_t(s.out_c), -bias_bound, bias_bound);
  const RequantData requant = MakeRequant(random, s.out_c, acc_std, corner_requant, false);

  const WeightShape shape{s.out_c, s.kernel_h, s.kernel_w, s.in_c};
  const std::vector<uint8_t> packed = Pack(filter, shape);
  Conv2DParams params;
  params.stride_h = s.stride_h;
  params.stride_w = s.stride_w;
  params.pad_top = s.pad_top;
  params.pad_left = s.pad_left;
  params.input_zero_point =
      values == Values::kRandom && random.Chance(0.5) ? random.Int(-128, 127) : (random.Chance(0.5) ? -128 : 127);
  params.requant = requant.View();
  ConvFilter conv_filter{filter.data(), bias.data(), s.out_c, s.kernel_h, s.kernel_w, s.in_c, packed.data()};

  const StridedTensor blank = testing::RandomLayoutTensor(out_h, out_w, s.out_c, random);
  StridedTensor expected = blank;
  ReferenceKernels().conv2d(params, input.ConstView(), conv_filter, expected.View());

  for (const KernelTable* table : OptimizedTables()) {
    for (WorkerPool* workers : {static_cast<WorkerPool*>(nullptr), static_cast<WorkerPool*>(pool)}) {
      SCOPED_TRACE(std::string(table->name) + (workers != nullptr ? " threaded" : ""));
      StridedTensor actual = blank;
      const host::KernelWorkspace workspace(*table, workers);
      params.workspace = workspace.get();
      table->conv2d(params, input.ConstView(), conv_filter, actual.View());
      const int64_t diff = FirstDifference(expected.storage(), actual.storage());
      ASSERT_EQ(diff, -1) << "storage byte " << diff << ": reference " << int(expected.storage()[size_t(diff)]) << ", "
                          << table->name << " " << int(actual.storage()[size_t(diff)]);
    }
  }
}

ConvShape RandomConvShape(Random& random, int32_t max_channels) {
  ConvShape s;
  const int32_t kernels[] = {1, 1, 2, 3, 3, 5, 7};
  s.kernel_h = kernels[random.Int(0, 6)];
  s.kernel_w = random.Chance(0.8) ? s.kernel_h : kernels[random.Int(0, 6)];
  s.stride_h = random.Int(1, 3);
  s.stride_w = random.Chance(0.8) ? s.stride_h : random.Int(1, 3);
  s.pad_top = random.Int(0, s.kernel_h - 1);
  s.pad_bottom = random.Int(0, s.kernel_h - 1);
  s.pad_left = random.Int(0, s.kernel_w - 1);
  s.pad_right = random.Int(0, s.kernel_w - 1);
  s.in_h = random.Int(std::max(1, s.kernel_h - s.pad_top - s.pad_bottom), 17);
  s.in_w = random.Int(std::max(1, s.kernel_w - s.pad_left - s.pad_right), 17);
  s.in_c = random.Chance(0.3) ? random.Int(1, 8) : random.Int(1, max_channels);
  s.out_c = random.Chance(0.3) ? random.Int(1, 20) : random.Int(1, max_channels);
  return s;
}

TEST(OptimizedKernelsTest, Conv2DRandomShapes) {
  Random random(601);
  host::ThreadPool pool(3);
  for (int i = 0; i < 300; ++i) CheckConv(RandomConvShape(random, 70), random, false, &pool);
}

TEST(OptimizedKernelsTest, Conv2DRequantizationCorners) {
  Random random(602);
  host::ThreadPool pool(2);
  for (int i = 0; i < 150; ++i) CheckConv(RandomConvShape(random, 40), random, true, &pool);
}

// Shapes of the real network (GoogLeNet's stem, reductions and 3x3 branches) at small sizes, and
// depths beyond one 2048-value panel chunk.
TEST(OptimizedKernelsTest, Conv2DNetworkShapesAndDeepChunks) {
  Random random(603);
  host::ThreadPool pool(2);
  const ConvShape shapes[] = {
      {23, 21, 3, 64, 7, 7, 2, 2, 3, 3, 3, 3},    // stem, 7x7/2
      {14, 14, 64, 192, 3, 3, 1, 1, 1, 1, 1, 1},  // conv3
      {7, 7, 192, 16, 1, 1, 1, 1, 0, 0, 0, 0},    // a reduction to 16 channels
      {7, 7, 96, 208, 3, 3, 1, 1, 1, 1, 1, 1},    // 13 blocks: tiles of 4, 4, 4, 1
      {5, 5, 24, 64, 3, 3, 1, 1, 1, 1, 1, 1},     // 24 input channels
      {6, 5, 300, 40, 3, 3, 1, 1, 1, 1, 1, 1},    // depth 2700: two chunks
      {3, 4, 4100, 33, 1, 1, 1, 1, 0, 0, 0, 0},   // depth 4100: three chunks within one tap
      {9, 9, 230, 20, 3, 3, 2, 2, 1, 0, 1, 0},    // chunk boundaries inside kernel rows
      // The direct path's band (conv_driver.h) refilled several times per task: 7x7/2 at 150
      // output columns; and rows so long that AVX-512's band holds one output row's fields and
      // AVX2's (int16) none, which falls back to the panel.
      {60, 300, 3, 20, 7, 7, 2, 2, 3, 3, 3, 3},
      {5, 2200, 3, 16, 3, 3, 1, 1, 1, 1, 1, 1},
  };
  for (const ConvShape& s : shapes) {
    CheckConv(s, random, false, &pool);
    CheckConv(s, random, true, &pool);
  }
}

// Fully connected: int8 and int32 outputs, random sizes, and the requantization of arbitrary
// accumulators (zero weights: the accumulator is the bias).
TEST(OptimizedKernelsTest, FullyConnected) {
  Random random(604);
  host::ThreadPool pool(2);
  for (int i = 0; i < 120; ++i) {
    const bool int32_output = random.Chance(0.4);
    const bool bias_only = random.Chance(0.2);
    const int32_t k = random.Chance(0.2) ? random.Int(1, 9) : random.Int(1, 3000);
    const int32_t o = bias_only ? random.Int(1, 4000) : random.Int(1, 300);
    SCOPED_TRACE("K " + std::to_string(k) + " O " + std::to_string(o) + (int32_output ? " int32" : " int8"));
    std::vector<int8_t> x = random.Int8s(size_t(k));
    std::vector<int8_t> w =
        bias_only ? std::vector<int8_t>(size_t(k) * size_t(o), 0) : random.Int8s(size_t(k) * size_t(o), -127, 127);
    const int32_t bias_bound = INT32_MAX - k * 255 * 128;
    const double acc_std = std::sqrt(double(k)) * 74.0 * 73.0;
    const std::vector<int32_t> bias = random.Int32s(size_t(o), bias_only ? -bias_bound : -int32_t(acc_std),
                                                    bias_only ? bias_bound : int32_t(acc_std));
    const RequantData requant = MakeRequant(random, o, acc_std, bias_only || random.Chance(0.3), int32_output);
    const std::vector<uint8_t> packed = Pack(w, WeightShape{o, 1, 1, k});
    FullyConnectedParams params;
    params.input_size = k;
    params.output_size = o;
    params.input_zero_point = random.Int(-128, 127);
    params.requant = requant.View();
    params.packed_weights = packed.data();
    for (const KernelTable* table : OptimizedTables()) {
      for (WorkerPool* workers : {static_cast<WorkerPool*>(nullptr), static_cast<WorkerPool*>(&pool)}) {
        SCOPED_TRACE(std::string(table->name) + (workers != nullptr ? " threaded" : ""));
        const host::KernelWorkspace workspace(*table, workers);
        params.workspace = workspace.get();
        if (int32_output) {
          std::vector<int32_t> expected(size_t(o) + 16, 7), actual(size_t(o) + 16, 7);
          ReferenceKernels().fully_connected_int32(params, x.data(), w.data(), bias.data(), expected.data());
          table->fully_connected_int32(params, x.data(), w.data(), bias.data(), actual.data());
          ASSERT_EQ(expected, actual);
        } else {
          std::vector<int8_t> expected(size_t(o) + 16, 7), actual(size_t(o) + 16, 7);
          ReferenceKernels().fully_connected_int8(params, x.data(), w.data(), bias.data(), expected.data());
          table->fully_connected_int8(params, x.data(), w.data(), bias.data(), actual.data());
          ASSERT_EQ(expected, actual);
        }
      }
    }
  }
}

// Without packed weights an optimised table must still give the reference's bits (it runs the
// reference kernel).
TEST(OptimizedKernelsTest, WithoutPackedWeightsFallsBackToReference) {
  Random random(605);
  const ConvShape s{9, 8, 12, 20, 3, 3, 1, 1, 1, 1, 1, 1};
  StridedTensor input = testing::RandomLayoutTensor(s.in_h, s.in_w, s.in_c, random);
  const std::vector<int8_t> filter = random.Int8s(size_t(20 * 9 * 12), -127, 127);
  const std::vector<int32_t> bias = random.Int32s(20, -20000, 20000);
  const RequantData requant = MakeRequant(random, 20, 20000, false, false);
  Conv2DParams params;
  params.pad_top = params.pad_left = 1;
  params.requant = requant.View();
  const ConvFilter conv_filter{filter.data(), bias.data(), 20, 3, 3, 12, nullptr};
  const StridedTensor blank = testing::RandomLayoutTensor(9, 8, 20, random);
  StridedTensor expected = blank;
  ReferenceKernels().conv2d(params, input.ConstView(), conv_filter, expected.View());
  for (const KernelTable* table : OptimizedTables()) {
    StridedTensor actual = blank;
    table->conv2d(params, input.ConstView(), conv_filter, actual.View());
    EXPECT_EQ(expected.storage(), actual.storage()) << table->name;
  }
}

// LSTM cells over several steps (the state carried): random sizes, every cell format, gate
// pre-activations from small to saturated.
TEST(OptimizedKernelsTest, LstmCell) {
  Random random(608);
  for (int i = 0; i < 40; ++i) {
    const int32_t k = random.Chance(0.3) ? random.Int(1, 20) : random.Int(1, 1100);
    const int32_t units = random.Chance(0.3) ? random.Int(1, 8) : random.Int(1, 80);
    const int32_t rows = 4 * units;
    SCOPED_TRACE("K " + std::to_string(k) + " U " + std::to_string(units));
    const std::vector<int8_t> wx = random.Int8s(size_t(rows) * size_t(k), -127, 127);
    const std::vector<int8_t> wh = random.Int8s(size_t(rows) * size_t(units), -127, 127);
    const std::vector<int32_t> bias = random.Int32s(size_t(rows), -300000, 300000);
    std::vector<int32_t> in_mult, in_shift, rec_mult, rec_shift;
    const double spread = random.Real(0.2, 30.0);  // gate pre-activations of about +-spread / 8
    for (int32_t r = 0; r < rows; ++r) {
      const testing::QuantizedMultiplier a =
          testing::QuantizeMultiplier(spread * 4096 / (std::sqrt(double(k)) * 74 * 73) * random.Real(0.5, 1.5));
      const testing::QuantizedMultiplier b =
          testing::QuantizeMultiplier(spread * 4096 / (std::sqrt(double(units)) * 74 * 73) * random.Real(0.5, 1.5));
      in_mult.push_back(a.multiplier);
      in_shift.push_back(a.shift);
      rec_mult.push_back(b.multiplier);
      rec_shift.push_back(b.shift);
    }
    const testing::QuantizedMultiplier hidden = testing::QuantizeMultiplier(127.0 / 1073741824.0);
    LstmCellParams params;
    params.input_size = k;
    params.units = units;
    params.input_zero_point = random.Int(-128, 127);
    params.hidden_zero_point = random.Int(-20, 20);
    params.input_multiplier = in_mult.data();
    params.input_shift = in_shift.data();
    params.recurrent_multiplier = rec_mult.data();
    params.recurrent_shift = rec_shift.data();
    params.hidden_multiplier = hidden.multiplier;
    params.hidden_shift = hidden.shift;
    params.cell_integer_bits = random.Int(kMinCellIntegerBits, kMaxCellIntegerBits);
    const std::vector<uint8_t> packed_x = Pack(wx, WeightShape{rows, 1, 1, k});
    const std::vector<uint8_t> packed_h = Pack(wh, WeightShape{rows, 1, 1, units});
    const LstmWeights weights{wx.data(), wh.data(), bias.data(), packed_x.data(), packed_h.data()};
    for (const KernelTable* table : OptimizedTables()) {
      SCOPED_TRACE(table->name);
      std::vector<int8_t> h_ref(size_t(units), 0), h_opt(size_t(units), 0);
      std::vector<int16_t> c_ref(size_t(units), 0), c_opt(size_t(units), 0);
      const host::KernelWorkspace workspace(*table, nullptr, units);
      params.workspace = workspace.get();
      for (int step = 0; step < 5; ++step) {
        const std::vector<int8_t> x = random.Int8s(size_t(k));
        std::vector<int8_t> out_ref(size_t(units) + 8, 9), out_opt(size_t(units) + 8, 9);
        ReferenceKernels().lstm_cell(params, x.data(), weights, h_ref.data(), c_ref.data(), out_ref.data());
        table->lstm_cell(params, x.data(), weights, h_opt.data(), c_opt.data(), out_opt.data());
        ASSERT_EQ(out_ref, out_opt) << "step " << step;
        ASSERT_EQ(h_ref, h_opt) << "step " << step;
        ASSERT_EQ(c_ref, c_opt) << "step " << step;
      }
    }
  }
}

// The element-wise update on every int16 pre-activation value of every gate and every cell state,
// for every cell format: 65,536 units, each gate row a different permutation of all values.
TEST(OptimizedKernels, LstmUpdateEqualsReferenceOnEveryValue) {
  constexpr int32_t kUnits = 65536;
  auto permuted = [](int32_t u, uint32_t odd, uint32_t offset) {  // a bijection of [0, 2^16)
    return static_cast<int16_t>(static_cast<uint16_t>(uint32_t(u) * odd + offset));
  };
  std::vector<int16_t> pre(4 * size_t(kUnits)), cell(kUnits);
  for (int32_t u = 0; u < kUnits; ++u) {
    pre[size_t(u)] = permuted(u, 1, 0);
    pre[size_t(kUnits + u)] = permuted(u, 7919, 11);
    pre[size_t(2 * kUnits + u)] = permuted(u, 40503, 1234);
    pre[size_t(3 * kUnits + u)] = permuted(u, 2654435761u, 99);
    cell[size_t(u)] = permuted(u, 52859, 4321);
  }
  const testing::QuantizedMultiplier hidden = testing::QuantizeMultiplier(127.0 / 1073741824.0);
  LstmCellParams params;
  params.units = kUnits;
  params.hidden_zero_point = 3;
  params.hidden_multiplier = hidden.multiplier;
  params.hidden_shift = hidden.shift;
  for (int32_t bits = kMinCellIntegerBits; bits <= kMaxCellIntegerBits; ++bits) {
    params.cell_integer_bits = bits;
    std::vector<int16_t> c_ref = cell;
    std::vector<int8_t> h_ref(kUnits);
    ReferenceKernels().lstm_update_units(params, pre.data(), c_ref.data(), h_ref.data());
    for (const KernelTable* table : OptimizedTables()) {
      SCOPED_TRACE(table->name);
      std::vector<int16_t> c_opt = cell;
      std::vector<int8_t> h_opt(kUnits);
      table->lstm_update_units(params, pre.data(), c_opt.data(), h_opt.data());
      ASSERT_EQ(c_ref, c_opt) << "cell_integer_bits " << bits;
      ASSERT_EQ(h_ref, h_opt) << "cell_integer_bits " << bits;
    }
  }
}

struct PoolShape {
  int32_t in_h, in_w, channels, filter_h, filter_w, stride_h, stride_w, pad_top, pad_left, out_h, out_w;
};

PoolShape RandomPoolShape(Random& random) {
  PoolShape s;
  s.filter_h = random.Int(1, 4);
  s.filter_w = random.Chance(0.8) ? s.filter_h : random.Int(1, 4);
  s.stride_h = random.Int(1, 3);
  s.stride_w = random.Chance(0.8) ? s.stride_h : random.Int(1, 3);
  s.pad_top = random.Int(0, s.filter_h - 1);
  s.pad_left = random.Int(0, s.filter_w - 1);
  const int32_t pad_bottom = random.Int(0, s.filter_h - 1);
  const int32_t pad_right = random.Int(0, s.filter_w - 1);
  s.in_h = random.Int(std::max(1, s.filter_h - s.pad_top - pad_bottom), 30);
  s.in_w = random.Int(std::max(1, s.filter_w - s.pad_left - pad_right), 30);
  s.channels = random.Chance(0.5) ? random.Int(1, 20) : random.Int(1, 700);
  const bool ceil = random.Chance(0.5);
  s.out_h = static_cast<int32_t>(PoolOutputSize(s.in_h, s.filter_h, s.stride_h, s.pad_top, pad_bottom, ceil));
  s.out_w = static_cast<int32_t>(PoolOutputSize(s.in_w, s.filter_w, s.stride_w, s.pad_left, pad_right, ceil));
  return s;
}

TEST(OptimizedKernelsTest, Pools) {
  Random random(606);
  host::ThreadPool pool(2);
  for (int i = 0; i < 200; ++i) {
    PoolShape s = RandomPoolShape(random);
    if (i < 4) s = PoolShape{1 + i, 7, 1024, 7, 7, 1, 1, 0, 0, 1, 1};              // the global average pool, clipped
    if (i >= 4 && i < 7) s = PoolShape{23, 21, 66 + i, 17, 19, 3, 2, 2, 3, 3, 3};  // windows of > 256 pixels
    // The max pool's row buffer (pool_driver.h) in column ranges (a row of 400 x 60 bytes) and in
    // channel chunks (7 columns of 3000 channels).
    if (i == 7) s = PoolShape{5, 400, 60, 3, 3, 1, 1, 1, 1, 5, 400};
    if (i == 8) s = PoolShape{4, 9, 3000, 3, 7, 2, 2, 1, 3, 2, 3};
    if (s.out_h < 1 || s.out_w < 1) continue;
    SCOPED_TRACE("case " + std::to_string(i));
    StridedTensor input = testing::RandomLayoutTensor(s.in_h, s.in_w, s.channels, random);
    const Values values = RandomValues(random);
    std::vector<int8_t> unused;
    FillValues(values, random, input, unused);
    Pool2DParams params;
    params.filter_h = s.filter_h;
    params.filter_w = s.filter_w;
    params.stride_h = s.stride_h;
    params.stride_w = s.stride_w;
    params.pad_top = s.pad_top;
    params.pad_left = s.pad_left;
    const StridedTensor blank = testing::RandomLayoutTensor(s.out_h, s.out_w, s.channels, random);
    StridedTensor expected_max = blank;
    StridedTensor expected_average = blank;
    ReferenceKernels().max_pool2d(params, input.ConstView(), expected_max.View());
    ReferenceKernels().average_pool2d(params, input.ConstView(), expected_average.View());
    for (const KernelTable* table : OptimizedTables()) {
      for (WorkerPool* workers : {static_cast<WorkerPool*>(nullptr), static_cast<WorkerPool*>(&pool)}) {
        SCOPED_TRACE(std::string(table->name) + (workers != nullptr ? " threaded" : ""));
        const host::KernelWorkspace workspace(*table, workers);
        params.workspace = workspace.get();
        StridedTensor actual = blank;
        table->max_pool2d(params, input.ConstView(), actual.View());
        ASSERT_EQ(expected_max.storage(), actual.storage()) << "max pool";
        actual = blank;
        table->average_pool2d(params, input.ConstView(), actual.View());
        ASSERT_EQ(expected_average.storage(), actual.storage()) << "average pool";
      }
    }
  }
}

// Big enough for every split to be used: 1 to 4 threads give the same bytes.
TEST(OptimizedKernelsTest, ThreadCountDoesNotChangeResults) {
  Random random(607);
  const ConvShape s{28, 28, 64, 96, 3, 3, 1, 1, 1, 1, 1, 1};
  StridedTensor input = testing::RandomLayoutTensor(s.in_h, s.in_w, s.in_c, random);
  const std::vector<int8_t> filter = random.Int8s(size_t(96 * 9 * 64), -127, 127);
  const std::vector<int32_t> bias = random.Int32s(96, -50000, 50000);
  const RequantData requant = MakeRequant(random, 96, std::sqrt(576.0) * 74 * 73, false, false);
  const std::vector<uint8_t> packed = Pack(filter, WeightShape{96, 3, 3, 64});
  Conv2DParams params;
  params.pad_top = params.pad_left = 1;
  params.input_zero_point = 3;
  params.requant = requant.View();
  const ConvFilter conv_filter{filter.data(), bias.data(), 96, 3, 3, 64, packed.data()};
  for (const KernelTable* table : OptimizedTables()) {
    SCOPED_TRACE(table->name);
    const StridedTensor blank = testing::RandomLayoutTensor(28, 28, 96, random);
    StridedTensor single = blank;
    const host::KernelWorkspace alone(*table, nullptr);
    params.workspace = alone.get();
    table->conv2d(params, input.ConstView(), conv_filter, single.View());
    for (int32_t threads = 1; threads <= 4; ++threads) {
      host::ThreadPool pool(threads);
      const host::KernelWorkspace workspace(*table, &pool);
      params.workspace = workspace.get();
      StridedTensor threaded = blank;
      table->conv2d(params, input.ConstView(), conv_filter, threaded.View());
      EXPECT_EQ(single.storage(), threaded.storage()) << threads << " threads";
    }
  }
}

}  // namespace
}  // namespace kestrel::kernels
