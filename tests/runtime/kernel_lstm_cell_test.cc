// LSTM cell (8x8_16) against (1) a model of the documented fixed-point steps written here:
// int64 dot products, the requantization's definition, gemmlowp's logistic/tanh (the contract
// names them), the documented rounding of the cell update; and (2) a float LSTM, to show the
// integer cell approximates sigmoid/tanh within the expected quantization error.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <string>
#include <vector>

#include "gemmlowp/fixedpoint/fixedpoint.h"
#include "kernel_test_support.h"
#include "kestrel/kernels/reference.h"

namespace kestrel::kernels {
namespace {

using testing::Clamp;
using testing::DefinedMultiplyByQuantizedMultiplier;
using testing::Random;
using testing::RoundHalfAwayDivideByPowerOfTwo;

template <int kIntegerBits>
int32_t GemmlowpTanh(int16_t raw) {
  return gemmlowp::tanh(gemmlowp::FixedPoint<int16_t, kIntegerBits>::FromRaw(raw)).raw();
}
int32_t GemmlowpLogisticQ3(int16_t raw) {
  return gemmlowp::logistic(gemmlowp::FixedPoint<int16_t, 3>::FromRaw(raw)).raw();
}
// tanh of a Q(bits).(15 - bits) value, bits = 0..6.
int32_t (*const kTanhOf[])(int16_t) = {GemmlowpTanh<0>, GemmlowpTanh<1>, GemmlowpTanh<2>, GemmlowpTanh<3>,
                                       GemmlowpTanh<4>, GemmlowpTanh<5>, GemmlowpTanh<6>};

struct LstmCase {
  int32_t input_size = 0;
  int32_t units = 0;
  std::vector<int8_t> input_weights;      // [4U, K]
  std::vector<int8_t> recurrent_weights;  // [4U, U]
  std::vector<int32_t> bias;              // [4U]
  std::vector<int32_t> input_multiplier, input_shift, recurrent_multiplier, recurrent_shift;
  int32_t hidden_multiplier = 0;
  int32_t hidden_shift = 0;
  int32_t input_zero_point = 0;
  int32_t hidden_zero_point = 0;
  int32_t cell_integer_bits = 4;

  LstmCellParams Params() const {
    LstmCellParams p;
    p.input_size = input_size;
    p.units = units;
    p.input_zero_point = input_zero_point;
    p.hidden_zero_point = hidden_zero_point;
    p.input_multiplier = input_multiplier.data();
    p.input_shift = input_shift.data();
    p.recurrent_multiplier = recurrent_multiplier.data();
    p.recurrent_shift = recurrent_shift.data();
    p.hidden_multiplier = hidden_multiplier;
    p.hidden_shift = hidden_shift;
    p.cell_integer_bits = cell_integer_bits;
    return p;
  }
  LstmWeights Weights() const { return LstmWeights{input_weights.data(), recurrent_weights.data(), bias.data()}; }
};

struct LstmState {
  std::vector<int8_t> h;
  std::vector<int16_t> c;
};

// One step of the documented cell (docs/integer-arithmetic.md, "LSTM cell").
LstmState ModelStep(const LstmCase& m, const std::vector<int8_t>& x, const LstmState& state) {
  const size_t k_size = size_t(m.input_size);
  const size_t units = size_t(m.units);
  auto pre_activation = [&](size_t r) {
    int64_t input_acc = m.bias[r];
    for (size_t k = 0; k < k_size; ++k) {
      input_acc += (int64_t{x[k]} - m.input_zero_point) * m.input_weights[r * k_size + k];
    }
    int64_t recurrent_acc = 0;
    for (size_t j = 0; j < units; ++j) {
      recurrent_acc += (int64_t{state.h[j]} - m.hidden_zero_point) * m.recurrent_weights[r * units + j];
    }
    EXPECT_TRUE(std::abs(input_acc) <= INT32_MAX && std::abs(recurrent_acc) <= INT32_MAX);
    const int64_t sum =
        int64_t{DefinedMultiplyByQuantizedMultiplier(input_acc, m.input_multiplier[r], m.input_shift[r])} +
        DefinedMultiplyByQuantizedMultiplier(recurrent_acc, m.recurrent_multiplier[r], m.recurrent_shift[r]);
    return static_cast<int16_t>(Clamp(sum, INT16_MIN, INT16_MAX));  // Q3.12
  };
  LstmState next{std::vector<int8_t>(units), std::vector<int16_t>(units)};
  for (size_t u = 0; u < units; ++u) {
    const int64_t i = GemmlowpLogisticQ3(pre_activation(u));
    const int64_t f = GemmlowpLogisticQ3(pre_activation(units + u));
    const int64_t g = GemmlowpTanh<3>(pre_activation(2 * units + u));
    const int64_t o = GemmlowpLogisticQ3(pre_activation(3 * units + u));
    const int64_t cell = RoundHalfAwayDivideByPowerOfTwo(f * state.c[u], 15) +
                         RoundHalfAwayDivideByPowerOfTwo(i * g, 15 + m.cell_integer_bits);
    next.c[u] = static_cast<int16_t>(Clamp(cell, INT16_MIN, INT16_MAX));
    const int64_t out = o * kTanhOf[m.cell_integer_bits](next.c[u]);
    next.h[u] = static_cast<int8_t>(Clamp(
        int64_t{DefinedMultiplyByQuantizedMultiplier(out, m.hidden_multiplier, m.hidden_shift)} + m.hidden_zero_point,
        -128, 127));
  }
  return next;
}

// Runs the kernel for one step on copies of `state` placed between guard values.
LstmState KernelStep(const LstmCase& m, const std::vector<int8_t>& x, const LstmState& state) {
  const size_t units = size_t(m.units);
  constexpr size_t kGuard = 16;
  std::vector<int8_t> h_state(units + kGuard, 99), h_out(units + kGuard, 98);
  std::vector<int16_t> c_state(units + kGuard, 12345);
  std::copy(state.h.begin(), state.h.end(), h_state.begin());
  std::copy(state.c.begin(), state.c.end(), c_state.begin());
  ReferenceKernels().lstm_cell(m.Params(), x.data(), m.Weights(), h_state.data(), c_state.data(), h_out.data());
  for (size_t g = units; g < units + kGuard; ++g) {
    EXPECT_TRUE(h_state[g] == 99 && h_out[g] == 98 && c_state[g] == 12345) << "wrote past the state";
  }
  EXPECT_TRUE(std::equal(h_out.begin(), h_out.begin() + m.units, h_state.begin())) << "h_state != h_out";
  return LstmState{std::vector<int8_t>(h_out.begin(), h_out.begin() + m.units),
                   std::vector<int16_t>(c_state.begin(), c_state.begin() + m.units)};
}

LstmCase RandomCase(Random& random) {
  LstmCase m;
  m.input_size = random.Int(1, 90);
  m.units = random.Int(1, 40);
  const size_t rows = 4 * size_t(m.units);
  m.input_weights = random.Int8s(rows * size_t(m.input_size), -127, 127);
  m.recurrent_weights = random.Int8s(rows * size_t(m.units), -127, 127);
  m.input_zero_point = random.Int(-128, 127);
  m.hidden_zero_point = random.Int(-128, 127);
  m.cell_integer_bits = random.Int(kMinCellIntegerBits, kMaxCellIntegerBits);
  const double input_std = std::sqrt(double(m.input_size)) * 74.0 * 73.0;
  const double recurrent_std = std::sqrt(double(m.units)) * 74.0 * 73.0;
  m.bias = random.Int32s(rows, -int32_t(input_std), int32_t(input_std));
  // Pre-activations of a few units in Q3.12 (4096 per unit); one case in eight saturates int16.
  const double spread = random.Chance(0.125) ? 40.0 : random.Real(0.3, 3.0);
  for (size_t r = 0; r < rows; ++r) {
    const testing::QuantizedMultiplier in =
        testing::QuantizeMultiplier(spread * 4096 / input_std * random.Real(0.5, 2));
    const testing::QuantizedMultiplier rec =
        testing::QuantizeMultiplier(spread * 4096 / recurrent_std * random.Real(0.5, 2));
    m.input_multiplier.push_back(in.multiplier);
    m.input_shift.push_back(in.shift);
    m.recurrent_multiplier.push_back(rec.multiplier);
    m.recurrent_shift.push_back(rec.shift);
  }
  // s_h between 1/160 and 1/40: the hidden multiplier is 2^-30 / s_h.
  const testing::QuantizedMultiplier hidden = testing::QuantizeMultiplier(std::ldexp(random.Real(40, 160), -30));
  m.hidden_multiplier = hidden.multiplier;
  m.hidden_shift = hidden.shift;
  return m;
}

TEST(LstmCell, MatchesTheDocumentedStepsBitForBit) {
  Random random(53);
  int saturated_cells = 0;
  int64_t cells = 0;
  for (int n = 0; n < 300; ++n) {
    const LstmCase m = RandomCase(random);
    LstmState state{random.Int8s(size_t(m.units)), std::vector<int16_t>(size_t(m.units))};
    for (int16_t& c : state.c) c = static_cast<int16_t>(random.Int(INT16_MIN, INT16_MAX));
    for (int step = 0; step < 6; ++step) {
      const std::vector<int8_t> x = random.Int8s(size_t(m.input_size));
      const LstmState expected = ModelStep(m, x, state);
      const LstmState actual = KernelStep(m, x, state);
      ASSERT_EQ(actual.c, expected.c) << "case " << n << " step " << step << " cell_integer_bits "
                                      << m.cell_integer_bits;
      ASSERT_EQ(actual.h, expected.h) << "case " << n << " step " << step;
      for (const int16_t c : actual.c) saturated_cells += (c == INT16_MIN || c == INT16_MAX);
      cells += m.units;
      state = actual;
    }
  }
  EXPECT_LT(saturated_cells, cells / 4);  // most steps exercise the arithmetic, not only the clamps
}

TEST(LstmCell, GatesReadTheOldHiddenState) {
  // Unit 1's gates depend on h[0] only through the recurrent weights; if unit 0's new h were
  // visible to them, the result would differ from the model, which uses the old h throughout.
  Random random(59);
  LstmCase m = RandomCase(random);
  while (m.units < 2) m = RandomCase(random);
  const LstmState state{std::vector<int8_t>(size_t(m.units), -100), std::vector<int16_t>(size_t(m.units), 0)};
  const std::vector<int8_t> x(size_t(m.input_size), 0);
  EXPECT_EQ(KernelStep(m, x, state).h, ModelStep(m, x, state).h);
}

// gemmlowp's activations against the real functions over every int16 input.
TEST(LstmCell, ActivationAccuracy) {
  double logistic_error = 0;
  double tanh_error = 0;
  for (int32_t raw = INT16_MIN; raw <= INT16_MAX; ++raw) {
    const double x = raw / 4096.0;
    logistic_error =
        std::max(logistic_error, std::fabs(GemmlowpLogisticQ3(int16_t(raw)) - 32768.0 / (1 + std::exp(-x))));
    tanh_error = std::max(tanh_error, std::fabs(GemmlowpTanh<3>(int16_t(raw)) - 32768.0 * std::tanh(x)));
  }
  std::printf("gemmlowp Q3.12 -> Q0.15: logistic max error %.2f LSB, tanh %.2f LSB\n", logistic_error, tanh_error);
  EXPECT_LE(logistic_error, 7.0);  // measured 6.4
  EXPECT_LE(tanh_error, 13.0);     // measured 11.8
  for (int bits = kMinCellIntegerBits; bits <= kMaxCellIntegerBits; ++bits) {
    double error = 0;
    for (int32_t raw = INT16_MIN; raw <= INT16_MAX; ++raw) {
      const double x = std::ldexp(double(raw), bits - 15);
      error = std::max(error, std::fabs(kTanhOf[bits](int16_t(raw)) - 32768.0 * std::tanh(x)));
    }
    std::printf("gemmlowp tanh of Q%d.%d: max error %.2f LSB\n", bits, 15 - bits, error);
    EXPECT_LE(error, 13.0) << "cell_integer_bits " << bits;  // measured 11.2 .. 12.1
  }
}

// The float LSTM the integer one stands for: per-row symmetric int8 weights, int32 bias at
// s_x * s_w[row], x and h int8 with s = 1/127, cell state Q3.12 (cell_integer_bits 3).
TEST(LstmCell, ApproximatesTheFloatCell) {
  constexpr int32_t kInput = 256;
  constexpr int32_t kUnits = 64;
  constexpr int kSteps = 40;
  constexpr double kActivationScale = 1.0 / 127;  // x and h
  Random random(61);
  const size_t rows = 4 * kUnits;
  std::vector<double> wx(rows * kInput), wh(rows * kUnits), b(rows);
  for (double& w : wx) w = random.Real(-3.6, 3.6) / std::sqrt(double(kInput));
  for (double& w : wh) w = random.Real(-2.0, 2.0) / std::sqrt(double(kUnits));
  for (size_t r = 0; r < rows; ++r) b[r] = random.Real(-0.5, 0.5) + (r / kUnits == 1 ? 1.0 : 0.0);

  LstmCase m;
  m.input_size = kInput;
  m.units = kUnits;
  m.cell_integer_bits = 3;
  auto quantize_rows = [&](const std::vector<double>& w, int32_t columns, std::vector<int8_t>* q,
                           std::vector<double>* scales) {
    for (size_t r = 0; r < rows; ++r) {
      double largest = 0;
      for (int32_t k = 0; k < columns; ++k) largest = std::max(largest, std::fabs(w[r * size_t(columns) + size_t(k)]));
      scales->push_back(largest / 127);
      for (int32_t k = 0; k < columns; ++k) {
        q->push_back(static_cast<int8_t>(std::lround(w[r * size_t(columns) + size_t(k)] / scales->back())));
      }
    }
  };
  std::vector<double> sx_w, sh_w;
  quantize_rows(wx, kInput, &m.input_weights, &sx_w);
  quantize_rows(wh, kUnits, &m.recurrent_weights, &sh_w);
  for (size_t r = 0; r < rows; ++r) {
    m.bias.push_back(static_cast<int32_t>(std::lround(b[r] / (kActivationScale * sx_w[r]))));
    const testing::QuantizedMultiplier in = testing::QuantizeMultiplier(kActivationScale * sx_w[r] * 4096);
    const testing::QuantizedMultiplier rec = testing::QuantizeMultiplier(kActivationScale * sh_w[r] * 4096);
    m.input_multiplier.push_back(in.multiplier);
    m.input_shift.push_back(in.shift);
    m.recurrent_multiplier.push_back(rec.multiplier);
    m.recurrent_shift.push_back(rec.shift);
  }
  const testing::QuantizedMultiplier hidden = testing::QuantizeMultiplier(std::ldexp(1.0, -30) / kActivationScale);
  m.hidden_multiplier = hidden.multiplier;
  m.hidden_shift = hidden.shift;

  LstmState state{std::vector<int8_t>(kUnits, 0), std::vector<int16_t>(kUnits, 0)};
  std::vector<double> h(kUnits, 0.0), c(kUnits, 0.0);
  double max_h_error = 0, sum_h_error = 0, max_c_error = 0, max_c = 0;
  for (int step = 0; step < kSteps; ++step) {
    // The float cell sees exactly the values the int8 input stands for.
    const std::vector<int8_t> xq = random.Int8s(kInput, -127, 127);
    std::vector<double> gates(rows);
    for (size_t r = 0; r < rows; ++r) {
      double sum = b[r];
      for (size_t k = 0; k < kInput; ++k) sum += wx[r * kInput + k] * xq[k] * kActivationScale;
      for (size_t j = 0; j < kUnits; ++j) sum += wh[r * kUnits + j] * h[j];
      gates[r] = sum;
    }
    for (size_t u = 0; u < kUnits; ++u) {
      auto sigmoid = [](double v) { return 1 / (1 + std::exp(-v)); };
      c[u] = sigmoid(gates[kUnits + u]) * c[u] + sigmoid(gates[u]) * std::tanh(gates[2 * kUnits + u]);
      h[u] = sigmoid(gates[3 * kUnits + u]) * std::tanh(c[u]);
    }
    state = KernelStep(m, xq, state);
    for (size_t u = 0; u < kUnits; ++u) {
      const double h_error = std::fabs(state.h[u] * kActivationScale - h[u]);
      max_h_error = std::max(max_h_error, h_error);
      sum_h_error += h_error;
      max_c_error = std::max(max_c_error, std::fabs(std::ldexp(double(state.c[u]), -12) - c[u]));
      max_c = std::max(max_c, std::fabs(c[u]));
    }
  }
  const double mean_h_error = sum_h_error / (kSteps * kUnits);
  std::printf(
      "LSTM %d -> %d, %d steps: h error max %.4f (%.2f LSB of 1/127), mean %.4f; cell error max %.4f "
      "(|c| up to %.2f)\n",
      kInput, kUnits, kSteps, max_h_error, max_h_error * 127, mean_h_error, max_c_error, max_c);
  RecordProperty("max_h_error", std::to_string(max_h_error));
  RecordProperty("mean_h_error", std::to_string(mean_h_error));
  EXPECT_LT(max_c, 8.0);  // inside the Q3.12 cell state's range
  // Seeds 61..65 measured 0.012..0.014 (1.5..1.8 LSB), mean 0.0023 (rounding alone is 0.0020);
  // the cell state 0.015..0.019.
  EXPECT_LE(max_h_error, 0.02);
  EXPECT_LE(mean_h_error, 0.004);
  EXPECT_LE(max_c_error, 0.03);
}

}  // namespace
}  // namespace kestrel::kernels
