#include "trainer/integer_reference/integer_reference.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <stdexcept>
#include <string>

#include "gemmlowp/fixedpoint/fixedpoint.h"

namespace kestrel::integer_reference {
namespace arithmetic {
namespace {

// floor(a / 2^exponent) for any sign, by mathematics rather than by shifting.
int64_t FloorDivideByPowerOfTwo(int64_t a, int exponent) {
  const int64_t divisor = int64_t{1} << exponent;
  int64_t quotient = a / divisor;  // truncates towards zero
  if (a % divisor != 0 && a < 0) quotient -= 1;
  return quotient;
}

int64_t Clamp(int64_t x, int64_t lo, int64_t hi) { return std::min(std::max(x, lo), hi); }

constexpr int64_t kInt32Min = std::numeric_limits<int32_t>::min();
constexpr int64_t kInt32Max = std::numeric_limits<int32_t>::max();

}  // namespace

int64_t RoundingDoublingHighMul(int64_t a, int64_t b) {
  if (a == kInt32Min && b == kInt32Min) return kInt32Max;
  // a * b * 2 / 2^32 = a * b / 2^31, rounded to nearest with ties upwards.
  return FloorDivideByPowerOfTwo(a * b + (int64_t{1} << 30), 31);
}

int64_t RoundingDivideByPowerOfTwo(int64_t x, int exponent) {
  if (exponent == 0) return x;
  // Half away from zero: round |x| / 2^e half up, then restore the sign.
  const int64_t magnitude = x < 0 ? -x : x;
  const int64_t rounded = FloorDivideByPowerOfTwo(magnitude + (int64_t{1} << (exponent - 1)), exponent);
  return x < 0 ? -rounded : rounded;
}

int64_t MultiplyByQuantizedMultiplier(int64_t x, int64_t multiplier, int shift) {
  const int left = shift > 0 ? shift : 0;
  const int right = shift > 0 ? 0 : -shift;
  const int64_t shifted = Clamp(x * (int64_t{1} << left), kInt32Min, kInt32Max);
  return RoundingDivideByPowerOfTwo(RoundingDoublingHighMul(shifted, multiplier), right);
}

}  // namespace arithmetic

namespace {

using arithmetic::MultiplyByQuantizedMultiplier;
using arithmetic::RoundingDivideByPowerOfTwo;

[[noreturn]] void Fail(const std::string& message) { throw std::runtime_error("integer reference: " + message); }

int64_t Clamp(int64_t x, int64_t lo, int64_t hi) { return std::min(std::max(x, lo), hi); }

int64_t TypeMin(fb::ElementType type) {
  switch (type) {
    case fb::ElementType::INT8:
      return std::numeric_limits<int8_t>::min();
    case fb::ElementType::INT16:
      return std::numeric_limits<int16_t>::min();
    case fb::ElementType::INT32:
      return std::numeric_limits<int32_t>::min();
  }
  Fail("unknown element type");
}

int64_t TypeMax(fb::ElementType type) {
  switch (type) {
    case fb::ElementType::INT8:
      return std::numeric_limits<int8_t>::max();
    case fb::ElementType::INT16:
      return std::numeric_limits<int16_t>::max();
    case fb::ElementType::INT32:
      return std::numeric_limits<int32_t>::max();
  }
  Fail("unknown element type");
}

int64_t ZeroPoint(const fb::TensorT& t) {
  if (!t.quantization || t.quantization->zero_point.empty()) return 0;
  return t.quantization->zero_point[0];
}

int64_t ElementCount(const fb::TensorT& t) {
  int64_t n = 1;
  for (int d : t.shape) n *= d;
  return n;
}

// Multiplier and shift for output channel c (a single pair applies to every channel).
struct Multiplier {
  int64_t multiplier;
  int shift;
};
Multiplier ChannelMultiplier(const fb::RequantizationT& r, size_t c) {
  const size_t i = r.multiplier.size() == 1 ? 0 : c;
  if (i >= r.multiplier.size() || i >= r.shift.size())
    Fail("requantization has no entry for channel " + std::to_string(c));
  return {r.multiplier[i], r.shift[i]};
}

// out = clamp(MBQM(acc) + zero_point, lo, hi), the addition in int64.
int64_t Requantize(int64_t acc, const Multiplier& m, int64_t zero_point, int64_t lo, int64_t hi) {
  return Clamp(MultiplyByQuantizedMultiplier(acc, m.multiplier, m.shift) + zero_point, lo, hi);
}

int64_t ActivationMin(fb::Activation activation, const fb::TensorT& output) {
  const int64_t type_min = TypeMin(output.type);
  return activation == fb::Activation::RELU ? std::max(type_min, ZeroPoint(output)) : type_min;
}

// Q0.15 logistic / tanh of a Q3.12 gate, as the arithmetic contract defines them (gemmlowp).
int64_t Logistic(int64_t q3_12) {
  using F3 = gemmlowp::FixedPoint<int16_t, 3>;
  return gemmlowp::logistic(F3::FromRaw(static_cast<int16_t>(q3_12))).raw();
}
int64_t Tanh(int64_t q3_12) {
  using F3 = gemmlowp::FixedPoint<int16_t, 3>;
  return gemmlowp::tanh(F3::FromRaw(static_cast<int16_t>(q3_12))).raw();
}
template <int kIntegerBits>
int64_t TanhOfCell(int64_t cell) {
  using F = gemmlowp::FixedPoint<int16_t, kIntegerBits>;
  return gemmlowp::tanh(F::FromRaw(static_cast<int16_t>(cell))).raw();
}
int64_t TanhOfCell(int64_t cell, int integer_bits) {
  switch (integer_bits) {
    case 0:
      return TanhOfCell<0>(cell);
    case 1:
      return TanhOfCell<1>(cell);
    case 2:
      return TanhOfCell<2>(cell);
    case 3:
      return TanhOfCell<3>(cell);
    case 4:
      return TanhOfCell<4>(cell);
    case 5:
      return TanhOfCell<5>(cell);
    case 6:
      return TanhOfCell<6>(cell);
  }
  Fail("cell_integer_bits " + std::to_string(integer_bits) + " outside 0..6");
}

}  // namespace

IntegerReference::IntegerReference(std::vector<uint8_t> model_bytes, HeadMode mode, int window)
    : mode_(mode), window_(window) {
  flatbuffers::Verifier verifier(model_bytes.data(), model_bytes.size());
  if (!fb::VerifyModelBuffer(verifier)) Fail("the model bytes do not verify as a Kestrel FlatBuffer");
  model_.reset(fb::GetModel(model_bytes.data())->UnPack());
  if (window_ <= 0) window_ = std::max(1, model_->sequence_length);
  values_.assign(model_->tensors.size(), {});
  Reset();
}

const fb::TensorT& IntegerReference::tensor_def(int index) const {
  if (index < 0 || static_cast<size_t>(index) >= model_->tensors.size()) {
    Fail("tensor index " + std::to_string(index) + " out of range");
  }
  return *model_->tensors[index];
}

std::vector<int64_t> IntegerReference::constant(int index) const {
  const fb::TensorT& t = tensor_def(index);
  if (t.buffer == 0 || t.buffer >= model_->buffers.size()) Fail("tensor '" + t.name + "' has no constant data");
  const std::vector<uint8_t>& bytes = model_->buffers[t.buffer]->data;
  const int64_t n = ElementCount(t);
  std::vector<int64_t> out(n);
  for (int64_t i = 0; i < n; ++i) {
    switch (t.type) {
      case fb::ElementType::INT8:
        out[i] = static_cast<int8_t>(bytes.at(i));
        break;
      case fb::ElementType::INT16: {
        int16_t v;
        std::memcpy(&v, &bytes.at(2 * i), 2);
        out[i] = v;
        break;
      }
      case fb::ElementType::INT32: {
        int32_t v;
        std::memcpy(&v, &bytes.at(4 * i), 4);
        out[i] = v;
        break;
      }
    }
  }
  return out;
}

void IntegerReference::ZeroState() {
  for (size_t i = 0; i < model_->tensors.size(); ++i) {
    const fb::TensorT& t = *model_->tensors[i];
    // Zero in real terms: the state's zero point.
    if (t.is_state) values_[i].assign(ElementCount(t), ZeroPoint(t));
  }
}

void IntegerReference::Reset() {
  features_.clear();
  ZeroState();
}

std::array<int32_t, 7> IntegerReference::Push(const std::vector<int8_t>& input) {
  const fb::TensorT& in = tensor_def(model_->input_tensor);
  if (static_cast<int64_t>(input.size()) != ElementCount(in)) {
    Fail("input has " + std::to_string(input.size()) + " values, the model's input tensor " +
         std::to_string(ElementCount(in)));
  }
  values_[model_->input_tensor].assign(input.begin(), input.end());
  for (const auto& op : model_->backbone) RunOperator(*op);

  if (!model_->head_recurrent.empty()) {
    if (mode_ == HeadMode::kCarriedState) {
      for (const auto& op : model_->head_recurrent) RunOperator(*op);
    } else {
      // Exactly what training with sequence length L sees: zero state, then the window's
      // features oldest first.
      features_.push_back(values_[model_->feature_tensor]);
      while (static_cast<int>(features_.size()) > window_) features_.pop_front();
      ZeroState();
      for (const std::vector<int64_t>& feature : features_) {
        values_[model_->feature_tensor] = feature;
        for (const auto& op : model_->head_recurrent) RunOperator(*op);
      }
    }
  }
  for (const auto& op : model_->head_readout) RunOperator(*op);

  const std::vector<int64_t>& pose = values_[model_->output_tensor];
  if (pose.size() != 7) Fail("output tensor holds " + std::to_string(pose.size()) + " values, expected 7");
  std::array<int32_t, 7> result;
  for (int i = 0; i < 7; ++i) result[i] = static_cast<int32_t>(pose[i]);
  return result;
}

void IntegerReference::RunOperator(const fb::OperatorT& op) {
  switch (op.options.type) {
    case fb::OperatorOptions::Conv2DOptions:
      return RunConv2D(op);
    case fb::OperatorOptions::Pool2DOptions:
      return RunPool2D(op);
    case fb::OperatorOptions::ConcatOptions:
      return RunConcat(op);
    case fb::OperatorOptions::FullyConnectedOptions:
      return RunFullyConnected(op);
    case fb::OperatorOptions::LstmCellOptions:
      return RunLstmCell(op);
    case fb::OperatorOptions::PoseOutputOptions:
      return RunPoseOutput(op);
    case fb::OperatorOptions::NONE:
      break;
  }
  Fail("operator '" + op.name + "' has no options");
}

const std::vector<int64_t>& IntegerReference::input_values(const fb::OperatorT& op, size_t i) const {
  if (i >= op.inputs.size()) Fail("operator '" + op.name + "' lacks input " + std::to_string(i));
  const std::vector<int64_t>& v = values_.at(op.inputs[i]);
  if (static_cast<int64_t>(v.size()) != ElementCount(tensor_def(op.inputs[i]))) {
    Fail("operator '" + op.name + "' reads tensor '" + tensor_def(op.inputs[i]).name + "' before it is written");
  }
  return v;
}

void IntegerReference::RunConv2D(const fb::OperatorT& op) {
  const auto& o = *op.options.AsConv2DOptions();
  const fb::TensorT& in_t = tensor_def(op.inputs.at(0));
  const fb::TensorT& filter_t = tensor_def(op.inputs.at(1));
  const fb::TensorT& out_t = tensor_def(op.outputs.at(0));
  const std::vector<int64_t>& in = input_values(op, 0);
  const std::vector<int64_t> filter = constant(op.inputs.at(1));
  const std::vector<int64_t> bias = constant(op.inputs.at(2));
  const int64_t in_h = in_t.shape.at(1), in_w = in_t.shape.at(2), in_c = in_t.shape.at(3);
  const int64_t out_h = out_t.shape.at(1), out_w = out_t.shape.at(2), out_c = out_t.shape.at(3);
  const int64_t k_h = filter_t.shape.at(1), k_w = filter_t.shape.at(2);
  const int64_t in_zp = ZeroPoint(in_t), out_zp = ZeroPoint(out_t);
  const int64_t lo = ActivationMin(o.activation, out_t), hi = TypeMax(out_t.type);
  std::vector<int64_t> out(out_h * out_w * out_c);
  for (int64_t oy = 0; oy < out_h; ++oy) {
    for (int64_t ox = 0; ox < out_w; ++ox) {
      for (int64_t oc = 0; oc < out_c; ++oc) {
        int64_t acc = bias.at(oc);
        for (int64_t ky = 0; ky < k_h; ++ky) {
          const int64_t iy = oy * o.stride_h - o.pad_top + ky;
          if (iy < 0 || iy >= in_h) continue;
          for (int64_t kx = 0; kx < k_w; ++kx) {
            const int64_t ix = ox * o.stride_w - o.pad_left + kx;
            if (ix < 0 || ix >= in_w) continue;
            for (int64_t ic = 0; ic < in_c; ++ic) {
              acc += (in[(iy * in_w + ix) * in_c + ic] - in_zp) * filter[((oc * k_h + ky) * k_w + kx) * in_c + ic];
            }
          }
        }
        out[(oy * out_w + ox) * out_c + oc] = Requantize(acc, ChannelMultiplier(*o.requant, oc), out_zp, lo, hi);
      }
    }
  }
  values_[op.outputs[0]] = std::move(out);
}

void IntegerReference::RunPool2D(const fb::OperatorT& op) {
  const auto& o = *op.options.AsPool2DOptions();
  const fb::TensorT& in_t = tensor_def(op.inputs.at(0));
  const fb::TensorT& out_t = tensor_def(op.outputs.at(0));
  const std::vector<int64_t>& in = input_values(op, 0);
  const int64_t in_h = in_t.shape.at(1), in_w = in_t.shape.at(2), c = in_t.shape.at(3);
  const int64_t out_h = out_t.shape.at(1), out_w = out_t.shape.at(2);
  std::vector<int64_t> out(out_h * out_w * c);
  for (int64_t oy = 0; oy < out_h; ++oy) {
    const int64_t y0 = std::max<int64_t>(oy * o.stride_h - o.pad_top, 0);
    const int64_t y1 = std::min<int64_t>(oy * o.stride_h - o.pad_top + o.filter_h, in_h);
    for (int64_t ox = 0; ox < out_w; ++ox) {
      const int64_t x0 = std::max<int64_t>(ox * o.stride_w - o.pad_left, 0);
      const int64_t x1 = std::min<int64_t>(ox * o.stride_w - o.pad_left + o.filter_w, in_w);
      const int64_t count = (y1 - y0) * (x1 - x0);
      if (count <= 0) Fail("pool '" + op.name + "' has an empty window");
      for (int64_t ch = 0; ch < c; ++ch) {
        int64_t max = std::numeric_limits<int64_t>::min(), sum = 0;
        for (int64_t y = y0; y < y1; ++y) {
          for (int64_t x = x0; x < x1; ++x) {
            const int64_t v = in[(y * in_w + x) * c + ch];
            max = std::max(max, v);
            sum += v;
          }
        }
        int64_t& result = out[(oy * out_w + ox) * c + ch];
        switch (o.kind) {
          case fb::PoolKind::MAXIMUM:
            result = max;
            break;
          case fb::PoolKind::AVERAGE: {
            // sum / count rounded half away from zero.
            const int64_t magnitude = ((sum < 0 ? -sum : sum) * 2 + count) / (2 * count);
            result = sum < 0 ? -magnitude : magnitude;
            break;
          }
        }
      }
    }
  }
  values_[op.outputs[0]] = std::move(out);
}

void IntegerReference::RunConcat(const fb::OperatorT& op) {
  const fb::TensorT& out_t = tensor_def(op.outputs.at(0));
  const int64_t pixels = out_t.shape.at(1) * out_t.shape.at(2), out_c = out_t.shape.at(3);
  std::vector<int64_t> out(pixels * out_c);
  int64_t offset = 0;
  for (size_t i = 0; i < op.inputs.size(); ++i) {
    const std::vector<int64_t>& in = input_values(op, i);
    const int64_t c = tensor_def(op.inputs[i]).shape.at(3);
    for (int64_t p = 0; p < pixels; ++p) {
      for (int64_t ch = 0; ch < c; ++ch) out[p * out_c + offset + ch] = in[p * c + ch];
    }
    offset += c;
  }
  values_[op.outputs[0]] = std::move(out);
}

void IntegerReference::RunFullyConnected(const fb::OperatorT& op) {
  const auto& o = *op.options.AsFullyConnectedOptions();
  const fb::TensorT& in_t = tensor_def(op.inputs.at(0));
  const fb::TensorT& out_t = tensor_def(op.outputs.at(0));
  const std::vector<int64_t>& in = input_values(op, 0);
  const std::vector<int64_t> weights = constant(op.inputs.at(1));
  const std::vector<int64_t> bias = constant(op.inputs.at(2));
  const int64_t k = ElementCount(in_t), n = ElementCount(out_t);
  const int64_t in_zp = ZeroPoint(in_t), out_zp = ZeroPoint(out_t);
  const int64_t lo = ActivationMin(o.activation, out_t), hi = TypeMax(out_t.type);
  std::vector<int64_t> out(n);
  for (int64_t r = 0; r < n; ++r) {
    int64_t acc = bias.at(r);
    for (int64_t j = 0; j < k; ++j) acc += (in[j] - in_zp) * weights.at(r * k + j);
    out[r] = Requantize(acc, ChannelMultiplier(*o.requant, r), out_zp, lo, hi);
  }
  values_[op.outputs[0]] = std::move(out);
}

void IntegerReference::RunLstmCell(const fb::OperatorT& op) {
  const auto& o = *op.options.AsLstmCellOptions();
  const fb::TensorT& x_t = tensor_def(op.inputs.at(0));
  const fb::TensorT& h_t = tensor_def(op.inputs.at(4));
  const std::vector<int64_t>& x = input_values(op, 0);
  const std::vector<int64_t> wx = constant(op.inputs.at(1));
  const std::vector<int64_t> wh = constant(op.inputs.at(2));
  const std::vector<int64_t> bias = constant(op.inputs.at(3));
  const std::vector<int64_t> h = input_values(op, 4);  // copies: h_state is rewritten below
  std::vector<int64_t>& c = values_.at(op.inputs.at(5));
  const int64_t k = ElementCount(x_t), units = ElementCount(h_t);
  const int64_t x_zp = ZeroPoint(x_t), h_zp = ZeroPoint(h_t);
  const int cell_bits = o.cell_integer_bits;

  // Gate pre-activations, Q3.12: input part (with the bias) and recurrent part requantized
  // separately, added, saturated to int16.
  std::vector<int64_t> gate(4 * units);
  for (int64_t r = 0; r < 4 * units; ++r) {
    int64_t acc_x = bias.at(r);
    for (int64_t j = 0; j < k; ++j) acc_x += (x[j] - x_zp) * wx.at(r * k + j);
    int64_t acc_h = 0;
    for (int64_t j = 0; j < units; ++j) acc_h += (h[j] - h_zp) * wh.at(r * units + j);
    const Multiplier mx = ChannelMultiplier(*o.input_requant, r);
    const Multiplier mh = ChannelMultiplier(*o.recurrent_requant, r);
    gate[r] = Clamp(MultiplyByQuantizedMultiplier(acc_x, mx.multiplier, mx.shift) +
                        MultiplyByQuantizedMultiplier(acc_h, mh.multiplier, mh.shift),
                    -32768, 32767);
  }
  const Multiplier m_hidden = ChannelMultiplier(*o.hidden_requant, 0);
  std::vector<int64_t> h_new(units);
  for (int64_t u = 0; u < units; ++u) {
    const int64_t i_gate = Logistic(gate[u]);
    const int64_t f_gate = Logistic(gate[units + u]);
    const int64_t g_gate = Tanh(gate[2 * units + u]);
    const int64_t o_gate = Logistic(gate[3 * units + u]);
    // Cell scale 2^-(15 - bits): f (Q0.15) * c needs / 2^15; i * g (Q0.30) needs / 2^(15 + bits).
    const int64_t cell = Clamp(
        RoundingDivideByPowerOfTwo(f_gate * c[u], 15) + RoundingDivideByPowerOfTwo(i_gate * g_gate, 15 + cell_bits),
        -32768, 32767);
    c[u] = cell;
    // o * tanh(c) is Q0.30; the hidden multiplier maps 2^-30 onto the hidden scale.
    h_new[u] = Requantize(o_gate * TanhOfCell(cell, cell_bits), m_hidden, h_zp, -128, 127);
  }
  values_.at(op.inputs.at(4)) = h_new;
  values_[op.outputs.at(0)] = std::move(h_new);
}

namespace {

// q / |q| in Q1.30, first nonzero component positive, all-zero -> identity
// (docs/integer-arithmetic.md, "Pose output"), computed with 128-bit products and a
// floating-point square root corrected to the exact integer one.
std::array<int64_t, 4> NormaliseQuaternion(const std::array<int64_t, 4>& q) {
  int64_t largest = 0;
  for (int64_t v : q) largest = std::max(largest, v < 0 ? -v : v);
  if (largest == 0) return {int64_t{1} << 30, 0, 0, 0};
  int length = 0;
  while ((int64_t{1} << length) <= largest) ++length;  // bit length of the largest magnitude
  std::array<int64_t, 4> b;
  for (int i = 0; i < 4; ++i) {
    b[i] = length <= 30 ? q[i] * (int64_t{1} << (30 - length)) : RoundingDivideByPowerOfTwo(q[i], length - 30);
  }
  for (int64_t v : b) {
    if (v == 0) continue;
    if (v < 0) {
      for (int64_t& x : b) x = -x;
    }
    break;
  }
  unsigned __int128 sum = 0;
  for (int64_t v : b) sum += static_cast<unsigned __int128>(static_cast<__int128>(v) * v);
  auto root = static_cast<unsigned __int128>(std::sqrt(static_cast<long double>(sum)));
  while (root * root > sum) --root;
  while ((root + 1) * (root + 1) <= sum) ++root;
  // round(sqrt(sum)): up when sum exceeds (root + 1/2)^2, i.e. sum - root^2 > root.
  const auto norm = static_cast<int64_t>(sum - root * root > root ? root + 1 : root);
  std::array<int64_t, 4> out;
  for (int i = 0; i < 4; ++i) {
    const __int128 n = static_cast<__int128>(b[i]) * (__int128{1} << 30);  // b * 2^30 (a shift of a negative is UB)
    const __int128 magnitude = ((n < 0 ? -n : n) * 2 + norm) / (2 * static_cast<__int128>(norm));
    out[i] = static_cast<int64_t>(n < 0 ? -magnitude : magnitude);
  }
  return out;
}

}  // namespace

void IntegerReference::RunPoseOutput(const fb::OperatorT& op) {
  const auto& o = *op.options.AsPoseOutputOptions();
  const std::vector<int64_t>& position = input_values(op, 0);
  const std::vector<int64_t>& orientation = input_values(op, 1);
  if (position.size() != 3 || orientation.size() != 4) Fail("pose output '" + op.name + "' needs 3 + 4 values");
  const Multiplier m = ChannelMultiplier(*o.position_requant, 0);
  std::vector<int64_t> pose(7);
  for (int i = 0; i < 3; ++i) pose[i] = MultiplyByQuantizedMultiplier(position[i], m.multiplier, m.shift);
  const std::array<int64_t, 4> q =
      NormaliseQuaternion({orientation[0], orientation[1], orientation[2], orientation[3]});
  std::copy(q.begin(), q.end(), pose.begin() + 3);
  values_[op.outputs.at(0)] = std::move(pose);
}

}  // namespace kestrel::integer_reference
