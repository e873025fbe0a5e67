#include "ops/operator_checker.h"

#include <cmath>

#include "kestrel/kernels/reference.h"
#include "kestrel/kernels/requantize.h"
#include "ops/operator.h"

namespace kestrel::ops {
namespace {

// Every dot product K * 255 * 128 + max|bias| must stay below this (no kernel can overflow int32).
constexpr int64_t kAccumulatorLimit = int64_t{1} << 31;
// Relative tolerance between a stored multiplier * 2^(shift - 31) and the ratio of the float
// scales: the rounding of the 31-bit multiplier itself is below 2^-30, a float product ~2^-23.
constexpr double kMultiplierTolerance = 1e-6;
constexpr double kBiasScaleTolerance = 1e-5;

}  // namespace

Status OperatorChecker::CheckStage(Stage stage) {
  if (stage == Stage::kRecurrent) {
    // The heads see the feature tensor and what they produce themselves, nothing of the backbone.
    readable_.Clear();
    readable_.Add(model_.feature_tensor());
  }
  const check::OperatorVector* list = check::OperatorList(model_, stage);
  const int32_t count = list == nullptr ? 0 : static_cast<int32_t>(list->size());
  for (int32_t i = 0; i < count; ++i) {
    const OpRef op{stage, i, list->Get(static_cast<uint32_t>(i))};
    KESTREL_RETURN_IF_ERROR(CheckOperator(op, i == count - 1));
  }
  return Status::Ok();
}

Status OperatorChecker::CheckOperator(const OpRef& op, bool last_in_stage) {
  const fb::OperatorOptions type = op.op->options_type();
  const OperatorDef* def = OperatorDefOf(type);
  if (def == nullptr && type != fb::OperatorOptions::NONE) {
    return Status::Error(StatusCode::kUnsupported,
                         "%s[%" PRId32 "]: operator type %d is unknown to this runtime (format %" PRIu32 ")",
                         StageName(op.stage), op.index, static_cast<int>(type), Model::kFormatVersion);
  }
  if (def == nullptr || op.op->options() == nullptr) return OpError(op, "has no options");
  if ((def->stages & StageBit(op.stage)) == 0) {
    return OpError(op, "this operator type is not allowed in %s", StageName(op.stage));
  }
  if (op.stage == Stage::kReadout && (def == &kPoseOutput) != last_in_stage) {
    return OpError(op, "head_readout must end with its only PoseOutput operator");
  }
  const auto* inputs = op.op->inputs();
  const auto* outputs = op.op->outputs();
  const uint32_t expected_inputs = def->input_count;
  const uint32_t input_count = inputs == nullptr ? 0 : inputs->size();
  if (expected_inputs != 0 ? input_count != expected_inputs : input_count < 1) {
    return OpError(op, "has %" PRIu32 " inputs, expected %" PRIu32, input_count,
                   expected_inputs == 0 ? 1u : expected_inputs);
  }
  if (outputs == nullptr || outputs->size() != 1) {
    return OpError(op, "has %" PRIu32 " outputs, expected 1", outputs == nullptr ? 0u : outputs->size());
  }
  for (uint32_t i = 0; i < input_count; ++i) {
    if (inputs->Get(i) < 0 || inputs->Get(i) >= TensorCount()) {
      return OpError(op, "input %" PRIu32 " is tensor %" PRId32 ", out of range (the model has %" PRId32 " tensors)", i,
                     inputs->Get(i), TensorCount());
    }
  }
  if (op.output() < 0 || op.output() >= TensorCount()) {
    return OpError(op, "output is tensor %" PRId32 ", out of range (the model has %" PRId32 " tensors)", op.output(),
                   TensorCount());
  }
  KESTREL_RETURN_IF_ERROR(def->check(*this, op));
  // Every activation is written by exactly one operator (the planner's lifetimes rely on it).
  const int32_t out = op.output();
  if (produced_.Has(out) || out == model_.input_tensor()) {
    return OpError(op, "%s is already written by an earlier operator (or is the model input)",
                   Operand(*this, "output", out).text);
  }
  produced_.Add(out);
  readable_.Add(out);
  return Status::Ok();
}

Status OperatorChecker::OpError(const OpRef& op, const char* format, ...) const {
  char prefix[96];
  std::snprintf(prefix, sizeof prefix, "%s[%" PRId32 "] '%s' (%s): ", StageName(op.stage), op.index,
                check::PrintableName(op.op->name()).text, OperatorTypeName(op.op->options_type()));
  va_list args;
  va_start(args, format);
  Status status = check::ErrorWithPrefix(StatusCode::kInvalidModel, prefix, format, args);
  va_end(args);
  return status;
}

OperatorChecker::Operand::Operand(const OperatorChecker& checker, const char* role, int32_t index) {
  std::snprintf(text, sizeof text, "%s '%s' (tensor %" PRId32 ")", role,
                check::PrintableName(checker.T(index).name()).text, index);
}

Status OperatorChecker::ClaimState(const OpRef& op, const char* role, int32_t index) {
  if (state_used_.Has(index)) {
    return OpError(op, "%s is already the state of another operator", Operand(*this, role, index).text);
  }
  state_used_.Add(index);
  return Status::Ok();
}

Status OperatorChecker::ExpectActivationInput(const OpRef& op, const char* role, int32_t index) const {
  const fb::Tensor& t = T(index);
  if (t.buffer() != 0 || t.is_state()) {
    return OpError(op, "%s must be an activation, not a %s", Operand(*this, role, index).text,
                   t.is_state() ? "state tensor" : "constant");
  }
  if (!readable_.Has(index)) {
    return OpError(op, "%s %s", Operand(*this, role, index).text,
                   produced_.Has(index) ? "belongs to the backbone: a head reads only the feature tensor and "
                                          "what the head produces"
                                        : "is read before any operator produces it");
  }
  return Status::Ok();
}

Status OperatorChecker::ExpectOutput(const OpRef& op, int32_t index) const {
  const fb::Tensor& t = T(index);
  if (t.buffer() != 0 || t.is_state()) {
    return OpError(op, "%s cannot be a %s", Operand(*this, "output", index).text,
                   t.is_state() ? "state tensor" : "constant");
  }
  return Status::Ok();
}

Status OperatorChecker::ExpectConstant(const OpRef& op, const char* role, int32_t index) const {
  if (T(index).buffer() == 0) return OpError(op, "%s has no constant data", Operand(*this, role, index).text);
  return Status::Ok();
}

Status OperatorChecker::ExpectType(const OpRef& op, const char* role, int32_t index, fb::ElementType type) const {
  if (T(index).type() != type) {
    return OpError(op, "%s is %s, expected %s", Operand(*this, role, index).text, TypeName(T(index).type()),
                   TypeName(type));
  }
  return Status::Ok();
}

Status OperatorChecker::ExpectShape(const OpRef& op, const char* role, int32_t index, const Dims& expected) const {
  const Dims dims = DimsOf(T(index));
  bool same = dims.rank == expected.rank;
  for (int32_t i = 0; same && i < dims.rank; ++i) same = dims.d[i] == expected.d[i];
  if (!same) {
    return OpError(op, "%s has shape %s, expected %s", Operand(*this, role, index).text, ShapeText(dims).text,
                   ShapeText(expected).text);
  }
  return Status::Ok();
}

Status OperatorChecker::ExpectPerTensorQuantization(const OpRef& op, const char* role, int32_t index) const {
  if (!IsPerTensor(T(index))) {
    return OpError(op, "%s needs per-tensor quantization", Operand(*this, role, index).text);
  }
  return Status::Ok();
}

Status OperatorChecker::ExpectImage(const OpRef& op, const char* role, int32_t index) const {
  KESTREL_RETURN_IF_ERROR(ExpectType(op, role, index, fb::ElementType::INT8));
  const Dims dims = DimsOf(T(index));
  if (dims.rank != 4 || dims.d[0] != 1) {
    return OpError(op, "%s has shape %s, expected NHWC with N = 1", Operand(*this, role, index).text,
                   ShapeText(dims).text);
  }
  return ExpectPerTensorQuantization(op, role, index);
}

Status OperatorChecker::ExpectSameQuantization(const OpRef& op, const char* role, int32_t index, int32_t reference,
                                               const char* rule) const {
  const fb::Tensor& t = T(index);
  const fb::Tensor& r = T(reference);
  if (Scale(t) != Scale(r) || ZeroPoint(t) != ZeroPoint(r)) {
    return OpError(op, "%s: scale %g, zero point %" PRId32 "; tensor %" PRId32 ": %g, %" PRId32 " (%s)",
                   Operand(*this, role, index).text, static_cast<double>(Scale(t)), ZeroPoint(t), reference,
                   static_cast<double>(Scale(r)), ZeroPoint(r), rule);
  }
  return Status::Ok();
}

Status OperatorChecker::ExpectWeights(const OpRef& op, const char* role, int32_t index) const {
  KESTREL_RETURN_IF_ERROR(ExpectConstant(op, role, index));
  KESTREL_RETURN_IF_ERROR(ExpectType(op, role, index, fb::ElementType::INT8));
  const fb::Tensor& t = T(index);
  const fb::Quantization* q = t.quantization();
  if (q == nullptr || (q->channel_axis() != -1 && q->channel_axis() != 0)) {
    return OpError(op, "%s needs per-tensor or per-output-channel (axis 0) quantization",
                   Operand(*this, role, index).text);
  }
  for (uint32_t i = 0; i < q->zero_point()->size(); ++i) {
    if (q->zero_point()->Get(i) != 0) {
      return OpError(op, "%s has zero_point[%" PRIu32 "] = %" PRId32 ": weights are symmetric",
                     Operand(*this, role, index).text, i, q->zero_point()->Get(i));
    }
  }
  const auto* bytes = model_.buffers()->Get(t.buffer())->data();
  for (uint32_t i = 0; i < bytes->size(); ++i) {
    if (static_cast<int8_t>(bytes->Get(i)) == -128) {
      return OpError(op, "%s holds -128 at element %" PRIu32 ": weights lie in [-127, 127]",
                     Operand(*this, role, index).text, i);
    }
  }
  return Status::Ok();
}

Status OperatorChecker::ExpectBias(const OpRef& op, const char* role, int32_t index, int64_t channels,
                                   double input_scale, int32_t weights) const {
  KESTREL_RETURN_IF_ERROR(ExpectConstant(op, role, index));
  KESTREL_RETURN_IF_ERROR(ExpectType(op, role, index, fb::ElementType::INT32));
  Dims expected;
  expected.rank = 1;
  expected.d[0] = channels;
  KESTREL_RETURN_IF_ERROR(ExpectShape(op, role, index, expected));
  const fb::Tensor& t = T(index);
  if (t.quantization() == nullptr) return OpError(op, "%s has no quantization", Operand(*this, role, index).text);
  for (int64_t c = 0; c < channels; ++c) {
    const double expected_scale = input_scale * static_cast<double>(Scale(T(weights), c));
    const double scale = Scale(t, c);
    if (!(std::fabs(scale - expected_scale) <= kBiasScaleTolerance * expected_scale)) {
      return OpError(op, "%s has scale[%lld] = %g, input scale times weight scale is %g",
                     Operand(*this, role, index).text, static_cast<long long>(c), scale, expected_scale);
    }
  }
  return Status::Ok();
}

int64_t OperatorChecker::MaxAbsBias(int32_t index) const {
  const auto* bytes = model_.buffers()->Get(T(index).buffer())->data();
  int64_t max_abs = 0;
  for (uint32_t i = 0; i + 4 <= bytes->size(); i += 4) {
    int32_t value;
    std::memcpy(&value, bytes->data() + i, sizeof value);  // little endian, as the format says
    const int64_t magnitude = value < 0 ? -int64_t{value} : int64_t{value};
    if (magnitude > max_abs) max_abs = magnitude;
  }
  return max_abs;
}

Status OperatorChecker::CheckAccumulator(const OpRef& op, const char* what, int64_t terms, int32_t bias) const {
  const int64_t max_bias = bias < 0 ? 0 : MaxAbsBias(bias);
  if (terms * 255 * 128 + max_bias >= kAccumulatorLimit) {
    return OpError(op,
                   "%s: %lld products and |bias| up to %lld can overflow int32 (needs K * 255 * 128 + "
                   "max|bias| < 2^31)",
                   what, static_cast<long long>(terms), static_cast<long long>(max_bias));
  }
  return Status::Ok();
}

Status OperatorChecker::CheckRequant(const OpRef& op, const char* field, const fb::Requantization* r, int64_t channels,
                                     bool allow_single, double factor, const FloatVector* channel_scales) const {
  if (r == nullptr || r->multiplier() == nullptr || r->shift() == nullptr) {
    return OpError(op, "%s is missing", field);
  }
  const uint32_t count = r->multiplier()->size();
  if (r->shift()->size() != count || !(count == channels || (allow_single && count == 1))) {
    return OpError(op, "%s has %" PRIu32 " multipliers and %" PRIu32 " shifts, expected %lld%s", field, count,
                   r->shift()->size(), static_cast<long long>(channels), allow_single ? " or 1" : "");
  }
  for (int64_t c = 0; c < channels; ++c) {
    const uint32_t i = count == 1 ? 0 : static_cast<uint32_t>(c);
    const int32_t multiplier = r->multiplier()->Get(i);
    const int32_t shift = r->shift()->Get(i);
    if (multiplier < (int32_t{1} << 30)) {
      return OpError(op, "%s.multiplier[%" PRIu32 "] = %" PRId32 " outside [2^30, 2^31)", field, i, multiplier);
    }
    if (shift < kernels::kMinRequantShift || shift > kernels::kMaxRequantShift) {
      return OpError(op, "%s.shift[%" PRIu32 "] = %" PRId32 " outside %" PRId32 "..%" PRId32, field, i, shift,
                     kernels::kMinRequantShift, kernels::kMaxRequantShift);
    }
    const double scale = channel_scales == nullptr
                             ? 1.0
                             : channel_scales->Get(channel_scales->size() == 1 ? 0 : static_cast<uint32_t>(c));
    const double real = factor * scale;
    const double stored = std::ldexp(static_cast<double>(multiplier), shift - 31);
    if (!(std::fabs(stored - real) <= kMultiplierTolerance * real)) {
      return OpError(op, "%s[%lld] = %" PRId32 " * 2^(%" PRId32 " - 31) = %.9g, but the scales give %.9g", field,
                     static_cast<long long>(c), multiplier, shift, stored, real);
    }
  }
  return Status::Ok();
}

Status OperatorChecker::CheckActivation(const OpRef& op, fb::Activation activation, int32_t output) const {
  if (activation == fb::Activation::NONE) return Status::Ok();
  if (activation != fb::Activation::RELU) return OpError(op, "unknown activation %d", static_cast<int>(activation));
  if (T(output).type() != fb::ElementType::INT8) return OpError(op, "RELU needs an int8 output");
  if (ZeroPoint(T(output)) >= 127) {
    return OpError(op, "RELU output zero point %" PRId32 " leaves no positive values", ZeroPoint(T(output)));
  }
  return Status::Ok();
}

Status OperatorChecker::CheckWindowGeometry(const OpRef& op, const char* what, int32_t window_h, int32_t window_w,
                                            int32_t stride_h, int32_t stride_w, int32_t pad_top, int32_t pad_bottom,
                                            int32_t pad_left, int32_t pad_right) const {
  if (stride_h < 1 || stride_w < 1 || stride_h > kMaxDimension || stride_w > kMaxDimension) {
    return OpError(op, "strides %" PRId32 "x%" PRId32 " outside 1..%" PRId32, stride_h, stride_w, kMaxDimension);
  }
  // A pad as large as the window would make windows that see only padding.
  if (pad_top < 0 || pad_bottom < 0 || pad_top >= window_h || pad_bottom >= window_h || pad_left < 0 || pad_right < 0 ||
      pad_left >= window_w || pad_right >= window_w) {
    return OpError(op,
                   "pads (top %" PRId32 ", bottom %" PRId32 ", left %" PRId32 ", right %" PRId32
                   ") must lie in 0..%s size - 1 (%" PRId32 "x%" PRId32 ")",
                   pad_top, pad_bottom, pad_left, pad_right, what, window_h, window_w);
  }
  return Status::Ok();
}

}  // namespace kestrel::ops
