#include "model_verifier.h"

#include <cinttypes>
#include <cmath>
#include <cstdarg>
#include <cstdio>
#include <cstring>

#include "kestrel/crc32.h"
#include "kestrel/kernels/reference.h"
#include "kestrel/kernels/requantize.h"
#include "kestrel/output_shapes.h"
#include "kestrel/packed_weights.h"
#include "kestrel/preprocess.h"

namespace kestrel {
namespace {

using FloatVector = flatbuffers::Vector<float>;
using OperatorVector = flatbuffers::Vector<flatbuffers::Offset<fb::Operator>>;

constexpr int32_t kMaxDimension = 1 << 24;
// Every dot product K * 255 * 128 + max|bias| must stay below this (no kernel can overflow int32).
constexpr int64_t kAccumulatorLimit = int64_t{1} << 31;
constexpr int64_t kMaxPoolWindow = int64_t{1} << 23;  // reference.h: the int32 window sum cannot overflow
// Relative tolerance between a stored multiplier * 2^(shift - 31) and the ratio of the float
// scales: the rounding of the 31-bit multiplier itself is below 2^-30, a float product ~2^-23.
constexpr double kMultiplierTolerance = 1e-6;
constexpr double kBiasScaleTolerance = 1e-5;
constexpr uint32_t kMaxDepth = 16;  // Model > Operator > options > Requantization > vector
constexpr uint32_t kMaxTables = 1u << 18;
constexpr uint32_t kNameChars = 32;

// A name from the file in a form safe to print: printable ASCII, at most kNameChars characters.
struct PrintableName {
  char text[kNameChars + 4];
  explicit PrintableName(const flatbuffers::String* name) {
    size_t n = 0;
    if (name != nullptr) {
      for (uint32_t i = 0; i < name->size() && n < kNameChars; ++i) {
        const char c = name->c_str()[i];
        text[n++] = (c >= 0x20 && c < 0x7f) ? c : '?';
      }
      if (name->size() > kNameChars) {
        for (int i = 0; i < 3; ++i) text[n++] = '.';
      }
    }
    text[n] = '\0';
  }
};

Status ErrorWithPrefix(StatusCode code, const char* prefix, const char* format, va_list args) {
  char body[Status::kMessageCapacity];
  std::vsnprintf(body, sizeof body, format, args);
  return Status::Error(code, "%s%s", prefix, body);
}

Status Invalid(const char* format, ...) __attribute__((format(printf, 1, 2)));
Status Invalid(const char* format, ...) {
  va_list args;
  va_start(args, format);
  Status status = ErrorWithPrefix(StatusCode::kInvalidModel, "", format, args);
  va_end(args);
  return status;
}

// The set of tensors with some property, as a bitmap (no heap: bounded by kMaxTensors).
class TensorSet {
 public:
  void Clear() { std::memset(words_, 0, sizeof words_); }
  bool Has(int32_t index) const { return (words_[index >> 5] >> (index & 31)) & 1u; }
  void Add(int32_t index) { words_[index >> 5] |= 1u << (index & 31); }

 private:
  uint32_t words_[Model::kMaxTensors / 32] = {};
};

// Shape of a tensor that passed CheckTensor: rank 1..4, every dimension >= 1.
struct Dims {
  int32_t rank = 0;
  int64_t d[Model::kMaxRank] = {};
};

// "[1, 112, 112, 64]"
struct ShapeText {
  char text[64];
  explicit ShapeText(const Dims& dims) {
    size_t n = 0;
    text[n++] = '[';
    for (int32_t i = 0; i < dims.rank; ++i) {
      n += static_cast<size_t>(
          std::snprintf(text + n, sizeof text - n, i == 0 ? "%lld" : ", %lld", static_cast<long long>(dims.d[i])));
    }
    std::snprintf(text + n, sizeof text - n, "]");
  }
};

const char* TypeName(fb::ElementType type) {
  switch (type) {
    case fb::ElementType::INT8:
      return "int8";
    case fb::ElementType::INT16:
      return "int16";
    case fb::ElementType::INT32:
      return "int32";
  }
  return "unknown type";
}

const OperatorVector* OperatorList(const fb::Model& model, Stage stage) {
  switch (stage) {
    case Stage::kBackbone:
      return model.backbone();
    case Stage::kRecurrent:
      return model.head_recurrent();
    case Stage::kReadout:
      return model.head_readout();
  }
  return nullptr;
}

// One operator being checked, for messages: "backbone[3] 'conv2' (Conv2D): ...".
struct OpRef {
  Stage stage;
  int32_t index;
  const fb::Operator* op;
  int32_t input(uint32_t i) const { return op->inputs()->Get(i); }
  int32_t output() const { return op->outputs()->Get(0); }
};

// The semantic checks, after FlatBuffers' Verifier has accepted the structure and the top-level
// fields are known to be present.
class ModelChecker {
 public:
  ModelChecker(const uint8_t* data, const fb::Model& model, PackedWeightsCheck packed_check)
      : data_(data), model_(model), packed_check_(packed_check) {}

  Status Run() {
    KESTREL_RETURN_IF_ERROR(CheckBuffers());
    for (int32_t i = 0; i < TensorCount(); ++i) KESTREL_RETURN_IF_ERROR(CheckTensor(i));
    KESTREL_RETURN_IF_ERROR(CheckInput());
    readable_.Add(model_.input_tensor());
    KESTREL_RETURN_IF_ERROR(CheckStage(Stage::kBackbone));
    KESTREL_RETURN_IF_ERROR(CheckFeature());
    KESTREL_RETURN_IF_ERROR(CheckStage(Stage::kRecurrent));
    KESTREL_RETURN_IF_ERROR(CheckStage(Stage::kReadout));
    KESTREL_RETURN_IF_ERROR(CheckOutput());
    // Last, once the canonical weights are known to be valid: every packed copy (schema:
    // Tensor.packing) must be exactly PackWeights of them.
    for (int32_t i = 0; i < TensorCount(); ++i) {
      KESTREL_RETURN_IF_ERROR(VerifyPackedWeights(model_, i, packed_check_));
    }
    return Status::Ok();
  }

 private:
  int32_t TensorCount() const { return static_cast<int32_t>(model_.tensors()->size()); }
  const fb::Tensor& T(int32_t index) const { return *model_.tensors()->Get(static_cast<uint32_t>(index)); }

  static Dims DimsOf(const fb::Tensor& t) {
    Dims dims;
    dims.rank = static_cast<int32_t>(t.shape()->size());
    for (int32_t i = 0; i < dims.rank; ++i) dims.d[i] = t.shape()->Get(static_cast<uint32_t>(i));
    return dims;
  }
  static float Scale(const fb::Tensor& t, int64_t channel = 0) {
    const FloatVector* scale = t.quantization()->scale();
    return scale->Get(scale->size() == 1 ? 0 : static_cast<uint32_t>(channel));
  }
  static int32_t ZeroPoint(const fb::Tensor& t) { return t.quantization()->zero_point()->Get(0); }

  // --- messages -------------------------------------------------------------------------------

  Status TensorError(int32_t index, const char* format, ...) const __attribute__((format(printf, 3, 4))) {
    char prefix[80];
    std::snprintf(prefix, sizeof prefix, "tensor %" PRId32 " '%s': ", index, PrintableName(T(index).name()).text);
    va_list args;
    va_start(args, format);
    Status status = ErrorWithPrefix(StatusCode::kInvalidModel, prefix, format, args);
    va_end(args);
    return status;
  }

  Status OpErrorCode(StatusCode code, const OpRef& op, const char* format, va_list args) const {
    char prefix[96];
    std::snprintf(prefix, sizeof prefix, "%s[%" PRId32 "] '%s' (%s): ", StageName(op.stage), op.index,
                  PrintableName(op.op->name()).text, OperatorTypeName(op.op->options_type()));
    return ErrorWithPrefix(code, prefix, format, args);
  }

  Status OpError(const OpRef& op, const char* format, ...) const __attribute__((format(printf, 3, 4))) {
    va_list args;
    va_start(args, format);
    Status status = OpErrorCode(StatusCode::kInvalidModel, op, format, args);
    va_end(args);
    return status;
  }

  // Names an operand in an operator message: "filter 'conv1/w' (tensor 5)".
  struct Operand {
    char text[72];
    Operand(const ModelChecker& checker, const char* role, int32_t index) {
      std::snprintf(text, sizeof text, "%s '%s' (tensor %" PRId32 ")", role,
                    PrintableName(checker.T(index).name()).text, index);
    }
  };

  // --- the file as a whole --------------------------------------------------------------------

  Status CheckBuffers() const {
    const auto& buffers = *model_.buffers();
    const auto* empty = buffers.Get(0)->data();
    if (empty != nullptr && empty->size() != 0) {
      return Invalid("buffers[0] must be the empty buffer, it holds %" PRIu32 " bytes", empty->size());
    }
    for (uint32_t b = 1; b < buffers.size(); ++b) {
      const auto* bytes = buffers.Get(b)->data();
      if (bytes == nullptr || bytes->size() == 0) continue;
      const size_t offset = static_cast<size_t>(bytes->data() - data_);
      if (offset % Model::kBufferAlignment != 0) {
        return Invalid("buffers[%" PRIu32 "]: data at file offset %zu is not %zu-byte aligned", b, offset,
                       Model::kBufferAlignment);
      }
    }
    return Status::Ok();
  }

  Status CheckTensor(int32_t index) const {
    const fb::Tensor& t = T(index);
    const size_t element_bytes = ElementBytes(t.type());
    if (element_bytes == 0) {
      return TensorError(index, "type %d is not int8, int16 or int32", static_cast<int>(t.type()));
    }
    const auto* shape = t.shape();
    if (shape == nullptr || shape->size() < 1 || shape->size() > static_cast<uint32_t>(Model::kMaxRank)) {
      return TensorError(index, "shape has rank %" PRIu32 ", expected 1..%" PRId32,
                         shape == nullptr ? 0u : shape->size(), Model::kMaxRank);
    }
    int64_t elements = 1;
    for (uint32_t i = 0; i < shape->size(); ++i) {
      const int32_t dim = shape->Get(i);
      if (dim < 1 || dim > kMaxDimension) {
        return TensorError(index, "shape[%" PRIu32 "] = %" PRId32 " outside 1..%" PRId32, i, dim, kMaxDimension);
      }
      elements *= dim;
      if (elements > Model::kMaxTensorElements) {
        return TensorError(index, "more than %lld elements", static_cast<long long>(Model::kMaxTensorElements));
      }
    }
    const uint32_t buffer = t.buffer();
    if (buffer >= model_.buffers()->size()) {
      return TensorError(index, "buffer %" PRIu32 " out of range (the model has %" PRIu32 " buffers)", buffer,
                         model_.buffers()->size());
    }
    if (buffer != 0) {
      if (t.is_state())
        return TensorError(index, "a state tensor cannot have constant data (buffer %" PRIu32 ")", buffer);
      const auto* bytes = model_.buffers()->Get(buffer)->data();
      const size_t needed = static_cast<size_t>(elements) * element_bytes;
      const size_t held = bytes == nullptr ? 0 : bytes->size();
      if (held != needed) {
        return TensorError(index, "buffer %" PRIu32 " holds %zu bytes, %s %s needs %zu", buffer, held,
                           ShapeText(DimsOf(t)).text, TypeName(t.type()), needed);
      }
    }
    return CheckQuantization(index);
  }

  Status CheckQuantization(int32_t index) const {
    const fb::Tensor& t = T(index);
    const fb::Quantization* q = t.quantization();
    if (q == nullptr) return Status::Ok();  // required or forbidden by the operators that use it
    const FloatVector* scale = q->scale();
    const auto* zero_point = q->zero_point();
    if (scale == nullptr || zero_point == nullptr || scale->size() == 0 || scale->size() != zero_point->size()) {
      return TensorError(index, "quantization needs as many zero points as scales (>= 1), has %" PRIu32 " and %" PRIu32,
                         zero_point == nullptr ? 0u : zero_point->size(), scale == nullptr ? 0u : scale->size());
    }
    const int32_t axis = q->channel_axis();
    const int32_t rank = static_cast<int32_t>(t.shape()->size());
    if (axis == -1) {
      if (scale->size() != 1) {
        return TensorError(index, "per-tensor quantization (channel_axis -1) has %" PRIu32 " scales", scale->size());
      }
    } else if (axis < 0 || axis >= rank) {
      return TensorError(index, "quantization channel_axis %" PRId32 " outside -1..%" PRId32, axis, rank - 1);
    } else if (scale->size() != static_cast<uint32_t>(t.shape()->Get(static_cast<uint32_t>(axis)))) {
      return TensorError(
          index, "per-channel quantization along axis %" PRId32 " has %" PRIu32 " scales for %" PRId32 " channels",
          axis, scale->size(), t.shape()->Get(static_cast<uint32_t>(axis)));
    }
    for (uint32_t i = 0; i < scale->size(); ++i) {
      const float s = scale->Get(i);
      if (!std::isnormal(s) || s < 0.0f) {
        return TensorError(index, "quantization scale[%" PRIu32 "] = %g is not a positive normal number", i,
                           static_cast<double>(s));
      }
      const int32_t zp = zero_point->Get(i);
      const bool in_range = t.type() == fb::ElementType::INT8 ? (zp >= -128 && zp <= 127) : zp == 0;
      if (!in_range) {
        return TensorError(index, "zero_point[%" PRIu32 "] = %" PRId32 " outside %s", i, zp,
                           t.type() == fb::ElementType::INT8 ? "-128..127" : "{0} (int16 and int32 are symmetric)");
      }
    }
    return Status::Ok();
  }

  Status CheckInput() const {
    const fb::InputSpec& spec = *model_.input();
    if (spec.width() < 1 || spec.height() < 1 || spec.width() > kMaxImageSide || spec.height() > kMaxImageSide) {
      return Invalid("input: size %" PRId32 "x%" PRId32 " outside 1..%" PRId32, spec.width(), spec.height(),
                     kMaxImageSide);
    }
    int32_t channels = 0;
    switch (spec.color_order()) {
      case fb::ColorOrder::RGB:
      case fb::ColorOrder::BGR:
        channels = 3;
        break;
      case fb::ColorOrder::GRAY:
        channels = 1;
        break;
    }
    if (channels == 0) return Invalid("input: unknown color_order %d", static_cast<int>(spec.color_order()));
    if (spec.channels() != channels) {
      return Invalid("input: channels = %" PRId32 ", but color_order %s has %" PRId32, spec.channels(),
                     fb::EnumNameColorOrder(spec.color_order()), channels);
    }
    if (spec.resize() == fb::ResizeMode::CENTER_CROP) {
      const int32_t longer = spec.width() > spec.height() ? spec.width() : spec.height();
      if (spec.resize_shorter_side() < longer || spec.resize_shorter_side() > kMaxImageSide) {
        return Invalid("input: resize_shorter_side = %" PRId32 " outside %" PRId32 "..%" PRId32 " (the %" PRId32
                       "x%" PRId32 " crop must fit every frame)",
                       spec.resize_shorter_side(), longer, kMaxImageSide, spec.width(), spec.height());
      }
    } else if (spec.resize() != fb::ResizeMode::WHOLE_VIEW) {
      return Invalid("input: unknown resize mode %d", static_cast<int>(spec.resize()));
    }
    KESTREL_RETURN_IF_ERROR(CheckResample(spec.resample()));
    const auto* multiplier = spec.pixel_multiplier_q16();
    const auto* offset = spec.pixel_offset_q16();
    if (multiplier == nullptr || offset == nullptr || multiplier->size() != static_cast<uint32_t>(channels) ||
        offset->size() != static_cast<uint32_t>(channels)) {
      return Invalid("input: pixel_multiplier_q16 and pixel_offset_q16 need %" PRId32 " values each, have %" PRIu32
                     " and %" PRIu32,
                     channels, multiplier == nullptr ? 0u : multiplier->size(),
                     offset == nullptr ? 0u : offset->size());
    }
    for (const FloatVector* v : {spec.mean(), spec.std()}) {
      if (v != nullptr && v->size() != static_cast<uint32_t>(channels) && v->size() != 0) {
        return Invalid("input: mean and std need %" PRId32 " values (or none), one has %" PRIu32, channels, v->size());
      }
    }
    const int32_t index = model_.input_tensor();
    const fb::Tensor& t = T(index);
    const Dims dims = DimsOf(t);
    if (t.type() != fb::ElementType::INT8 || dims.rank != 4 || dims.d[0] != 1 || dims.d[1] != spec.height() ||
        dims.d[2] != spec.width() || dims.d[3] != channels) {
      return TensorError(
          index, "the input tensor is %s %s, the input spec needs int8 [1, %" PRId32 ", %" PRId32 ", %" PRId32 "]",
          TypeName(t.type()), ShapeText(dims).text, spec.height(), spec.width(), channels);
    }
    if (t.buffer() != 0 || t.is_state()) {
      return TensorError(index, "the input tensor cannot be a constant or a state tensor");
    }
    if (!IsPerTensor(t)) return TensorError(index, "the input tensor needs per-tensor quantization");
    return CheckPixelTransform(spec, t);
  }

  // The pixel multipliers and offsets are derived from the mean, std and the input tensor's
  // quantization; when the file stores those too, each pair must be what FoldPixelNormalisation
  // makes of them (within 1 in Q16, the rounding of a double computed on another host).
  Status CheckPixelTransform(const fb::InputSpec& spec, const fb::Tensor& input) const {
    const FloatVector* mean = spec.mean();
    const FloatVector* std_dev = spec.std();
    if (mean == nullptr || std_dev == nullptr || mean->size() == 0 || std_dev->size() == 0) return Status::Ok();
    for (uint32_t c = 0; c < mean->size(); ++c) {
      int32_t multiplier = 0, offset = 0;
      if (!FoldPixelNormalisation(mean->Get(c), std_dev->Get(c), Scale(input), ZeroPoint(input), &multiplier,
                                  &offset)) {
        return Invalid("input: mean[%" PRIu32 "] = %g and std[%" PRIu32
                       "] = %g with input scale %g give no int32 "
                       "pixel transform",
                       c, double(mean->Get(c)), c, double(std_dev->Get(c)), double(Scale(input)));
      }
      const int32_t stored[2] = {spec.pixel_multiplier_q16()->Get(c), spec.pixel_offset_q16()->Get(c)};
      const int32_t derived[2] = {multiplier, offset};
      const char* names[2] = {"pixel_multiplier_q16", "pixel_offset_q16"};
      for (int k = 0; k < 2; ++k) {
        if (int64_t{stored[k]} < int64_t{derived[k]} - 1 || int64_t{stored[k]} > int64_t{derived[k]} + 1) {
          return Invalid("input: %s[%" PRIu32 "] = %" PRId32
                         ", but mean %g, std %g, input scale %g and zero point "
                         "%" PRId32 " give %" PRId32,
                         names[k], c, stored[k], double(mean->Get(c)), double(std_dev->Get(c)), double(Scale(input)),
                         ZeroPoint(input), derived[k]);
        }
      }
    }
    return Status::Ok();
  }

  Status CheckResample(fb::ResampleFilter resample) const {
    switch (resample) {
      case fb::ResampleFilter::BILINEAR:
        return Status::Ok();
      case fb::ResampleFilter::AREA_WHEN_REDUCING:
        if (model_.format_version() < Model::kAreaResampleFormatVersion) {
          return Invalid("input: resample AREA_WHEN_REDUCING needs format_version %" PRIu32 ", the file says %" PRIu32
                         " (a format-1 runtime would resize bilinearly)",
                         Model::kAreaResampleFormatVersion, model_.format_version());
        }
        return Status::Ok();
    }
    return Invalid("input: unknown resample filter %d", static_cast<int>(resample));
  }

  static bool IsPerTensor(const fb::Tensor& t) {
    return t.quantization() != nullptr && t.quantization()->channel_axis() == -1;
  }

  // --- operators ------------------------------------------------------------------------------

  static bool AllowedIn(Stage stage, fb::OperatorOptions type) {
    switch (stage) {
      case Stage::kBackbone:
        return type == fb::OperatorOptions::Conv2DOptions || type == fb::OperatorOptions::Pool2DOptions ||
               type == fb::OperatorOptions::ConcatOptions || type == fb::OperatorOptions::FullyConnectedOptions;
      case Stage::kRecurrent:
        return type == fb::OperatorOptions::LstmCellOptions;
      case Stage::kReadout:
        return type == fb::OperatorOptions::FullyConnectedOptions || type == fb::OperatorOptions::PoseOutputOptions;
    }
    return false;
  }

  static uint32_t InputCount(fb::OperatorOptions type) {
    switch (type) {
      case fb::OperatorOptions::Conv2DOptions:
      case fb::OperatorOptions::FullyConnectedOptions:
        return 3;
      case fb::OperatorOptions::Pool2DOptions:
        return 1;
      case fb::OperatorOptions::LstmCellOptions:
        return 6;
      case fb::OperatorOptions::PoseOutputOptions:
        return 2;
      default:
        return 0;  // Concat: any number >= 1
    }
  }

  Status CheckStage(Stage stage) {
    if (stage == Stage::kRecurrent) {
      // The heads see the feature tensor and what they produce themselves, nothing of the backbone.
      readable_.Clear();
      readable_.Add(model_.feature_tensor());
    }
    const OperatorVector* list = OperatorList(model_, stage);
    const int32_t count = list == nullptr ? 0 : static_cast<int32_t>(list->size());
    for (int32_t i = 0; i < count; ++i) {
      const OpRef op{stage, i, list->Get(static_cast<uint32_t>(i))};
      KESTREL_RETURN_IF_ERROR(CheckOperator(op, i == count - 1));
    }
    return Status::Ok();
  }

  Status CheckOperator(const OpRef& op, bool last_in_stage) {
    const fb::OperatorOptions type = op.op->options_type();
    if (static_cast<uint8_t>(type) > static_cast<uint8_t>(fb::OperatorOptions::MAX)) {
      return Status::Error(StatusCode::kUnsupported,
                           "%s[%" PRId32 "]: operator type %d is unknown to this runtime (format %" PRIu32 ")",
                           StageName(op.stage), op.index, static_cast<int>(type), Model::kFormatVersion);
    }
    if (type == fb::OperatorOptions::NONE || op.op->options() == nullptr) return OpError(op, "has no options");
    if (!AllowedIn(op.stage, type)) return OpError(op, "this operator type is not allowed in %s", StageName(op.stage));
    if (op.stage == Stage::kReadout && (type == fb::OperatorOptions::PoseOutputOptions) != last_in_stage) {
      return OpError(op, "head_readout must end with its only PoseOutput operator");
    }
    const auto* inputs = op.op->inputs();
    const auto* outputs = op.op->outputs();
    const uint32_t expected_inputs = InputCount(type);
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
        return OpError(op, "input %" PRIu32 " is tensor %" PRId32 ", out of range (the model has %" PRId32 " tensors)",
                       i, inputs->Get(i), TensorCount());
      }
    }
    if (op.output() < 0 || op.output() >= TensorCount()) {
      return OpError(op, "output is tensor %" PRId32 ", out of range (the model has %" PRId32 " tensors)", op.output(),
                     TensorCount());
    }
    switch (type) {
      case fb::OperatorOptions::Conv2DOptions:
        KESTREL_RETURN_IF_ERROR(CheckConv2D(op, *op.op->options_as_Conv2DOptions()));
        break;
      case fb::OperatorOptions::Pool2DOptions:
        KESTREL_RETURN_IF_ERROR(CheckPool2D(op, *op.op->options_as_Pool2DOptions()));
        break;
      case fb::OperatorOptions::ConcatOptions:
        KESTREL_RETURN_IF_ERROR(CheckConcat(op, *op.op->options_as_ConcatOptions()));
        break;
      case fb::OperatorOptions::FullyConnectedOptions:
        KESTREL_RETURN_IF_ERROR(CheckFullyConnected(op, *op.op->options_as_FullyConnectedOptions()));
        break;
      case fb::OperatorOptions::LstmCellOptions:
        KESTREL_RETURN_IF_ERROR(CheckLstmCell(op, *op.op->options_as_LstmCellOptions()));
        break;
      case fb::OperatorOptions::PoseOutputOptions:
        KESTREL_RETURN_IF_ERROR(CheckPoseOutput(op, *op.op->options_as_PoseOutputOptions()));
        break;
      case fb::OperatorOptions::NONE:
        break;
    }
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

  // --- operand roles --------------------------------------------------------------------------

  Status ExpectActivationInput(const OpRef& op, const char* role, int32_t index) const {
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

  Status ExpectOutput(const OpRef& op, int32_t index) const {
    const fb::Tensor& t = T(index);
    if (t.buffer() != 0 || t.is_state()) {
      return OpError(op, "%s cannot be a %s", Operand(*this, "output", index).text,
                     t.is_state() ? "state tensor" : "constant");
    }
    return Status::Ok();
  }

  Status ExpectConstant(const OpRef& op, const char* role, int32_t index) const {
    if (T(index).buffer() == 0) return OpError(op, "%s has no constant data", Operand(*this, role, index).text);
    return Status::Ok();
  }

  Status ExpectType(const OpRef& op, const char* role, int32_t index, fb::ElementType type) const {
    if (T(index).type() != type) {
      return OpError(op, "%s is %s, expected %s", Operand(*this, role, index).text, TypeName(T(index).type()),
                     TypeName(type));
    }
    return Status::Ok();
  }

  Status ExpectShape(const OpRef& op, const char* role, int32_t index, const Dims& expected) const {
    const Dims dims = DimsOf(T(index));
    bool same = dims.rank == expected.rank;
    for (int32_t i = 0; same && i < dims.rank; ++i) same = dims.d[i] == expected.d[i];
    if (!same) {
      return OpError(op, "%s has shape %s, expected %s", Operand(*this, role, index).text, ShapeText(dims).text,
                     ShapeText(expected).text);
    }
    return Status::Ok();
  }

  Status ExpectPerTensorQuantization(const OpRef& op, const char* role, int32_t index) const {
    if (!IsPerTensor(T(index))) {
      return OpError(op, "%s needs per-tensor quantization", Operand(*this, role, index).text);
    }
    return Status::Ok();
  }

  // An int8 NHWC activation with batch 1 and one scale and zero point.
  Status ExpectImage(const OpRef& op, const char* role, int32_t index) const {
    KESTREL_RETURN_IF_ERROR(ExpectType(op, role, index, fb::ElementType::INT8));
    const Dims dims = DimsOf(T(index));
    if (dims.rank != 4 || dims.d[0] != 1) {
      return OpError(op, "%s has shape %s, expected NHWC with N = 1", Operand(*this, role, index).text,
                     ShapeText(dims).text);
    }
    return ExpectPerTensorQuantization(op, role, index);
  }

  Status ExpectSameQuantization(const OpRef& op, const char* role, int32_t index, int32_t reference,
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

  // int8 weights, symmetric per output channel (axis 0) or per tensor, values in [-127, 127].
  Status ExpectWeights(const OpRef& op, const char* role, int32_t index) const {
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

  // int32 bias [channels] with scale input_scale * weight_scale[c] and zero point 0.
  Status ExpectBias(const OpRef& op, const char* role, int32_t index, int64_t channels, double input_scale,
                    int32_t weights) const {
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

  int64_t MaxAbsBias(int32_t index) const {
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

  // A dot product of `terms` products of (int8 - zero point) and int8 weights, plus the bias.
  Status CheckAccumulator(const OpRef& op, const char* what, int64_t terms, int32_t bias) const {
    const int64_t max_bias = bias < 0 ? 0 : MaxAbsBias(bias);
    if (terms * 255 * 128 + max_bias >= kAccumulatorLimit) {
      return OpError(op,
                     "%s: %lld products and |bias| up to %lld can overflow int32 (needs K * 255 * 128 + "
                     "max|bias| < 2^31)",
                     what, static_cast<long long>(terms), static_cast<long long>(max_bias));
    }
    return Status::Ok();
  }

  // Requantization pairs for `channels` outputs; channel c must realise
  //   real multiplier = factor * channel_scales[c]      (channel_scales null: factor alone)
  // within kMultiplierTolerance. One pair for all channels is accepted where `allow_single`.
  Status CheckRequant(const OpRef& op, const char* field, const fb::Requantization* r, int64_t channels,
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

  // Fused activation: ReLU only where the output is an int8 activation that can represent more
  // than zero (its zero point is not the top of the range).
  Status CheckActivation(const OpRef& op, fb::Activation activation, int32_t output) const {
    if (activation == fb::Activation::NONE) return Status::Ok();
    if (activation != fb::Activation::RELU) return OpError(op, "unknown activation %d", static_cast<int>(activation));
    if (T(output).type() != fb::ElementType::INT8) return OpError(op, "RELU needs an int8 output");
    if (ZeroPoint(T(output)) >= 127) {
      return OpError(op, "RELU output zero point %" PRId32 " leaves no positive values", ZeroPoint(T(output)));
    }
    return Status::Ok();
  }

  Status CheckWindowGeometry(const OpRef& op, const char* what, int32_t window_h, int32_t window_w, int32_t stride_h,
                             int32_t stride_w, int32_t pad_top, int32_t pad_bottom, int32_t pad_left,
                             int32_t pad_right) const {
    if (stride_h < 1 || stride_w < 1 || stride_h > kMaxDimension || stride_w > kMaxDimension) {
      return OpError(op, "strides %" PRId32 "x%" PRId32 " outside 1..%" PRId32, stride_h, stride_w, kMaxDimension);
    }
    // A pad as large as the window would make windows that see only padding.
    if (pad_top < 0 || pad_bottom < 0 || pad_top >= window_h || pad_bottom >= window_h || pad_left < 0 ||
        pad_right < 0 || pad_left >= window_w || pad_right >= window_w) {
      return OpError(op,
                     "pads (top %" PRId32 ", bottom %" PRId32 ", left %" PRId32 ", right %" PRId32
                     ") must lie in 0..%s size - 1 (%" PRId32 "x%" PRId32 ")",
                     pad_top, pad_bottom, pad_left, pad_right, what, window_h, window_w);
    }
    return Status::Ok();
  }

  // --- the operators --------------------------------------------------------------------------

  Status CheckConv2D(const OpRef& op, const fb::Conv2DOptions& o) const {
    const int32_t in = op.input(0), filter = op.input(1), bias = op.input(2), out = op.output();
    KESTREL_RETURN_IF_ERROR(ExpectActivationInput(op, "input", in));
    KESTREL_RETURN_IF_ERROR(ExpectImage(op, "input", in));
    KESTREL_RETURN_IF_ERROR(ExpectWeights(op, "filter", filter));
    const Dims x = DimsOf(T(in));
    const Dims f = DimsOf(T(filter));
    if (f.rank != 4 || f.d[3] != x.d[3]) {
      return OpError(op, "%s has shape %s, expected OHWI with I = %lld input channels",
                     Operand(*this, "filter", filter).text, ShapeText(f).text, static_cast<long long>(x.d[3]));
    }
    const int64_t out_channels = f.d[0];
    const double input_scale = Scale(T(in));
    KESTREL_RETURN_IF_ERROR(ExpectBias(op, "bias", bias, out_channels, input_scale, filter));
    KESTREL_RETURN_IF_ERROR(ExpectOutput(op, out));
    KESTREL_RETURN_IF_ERROR(ExpectImage(op, "output", out));
    KESTREL_RETURN_IF_ERROR(CheckWindowGeometry(op, "kernel", static_cast<int32_t>(f.d[1]),
                                                static_cast<int32_t>(f.d[2]), o.stride_h(), o.stride_w(), o.pad_top(),
                                                o.pad_bottom(), o.pad_left(), o.pad_right()));
    Dims expected;
    expected.rank = 4;
    expected.d[0] = 1;
    expected.d[1] = ConvOutputSize(x.d[1], f.d[1], o.stride_h(), o.pad_top(), o.pad_bottom());
    expected.d[2] = ConvOutputSize(x.d[2], f.d[2], o.stride_w(), o.pad_left(), o.pad_right());
    expected.d[3] = out_channels;
    if (expected.d[1] < 1 || expected.d[2] < 1) {
      return OpError(op, "the %lldx%lld kernel does not fit the padded %lldx%lld input", static_cast<long long>(f.d[1]),
                     static_cast<long long>(f.d[2]), static_cast<long long>(x.d[1]), static_cast<long long>(x.d[2]));
    }
    KESTREL_RETURN_IF_ERROR(ExpectShape(op, "output", out, expected));
    KESTREL_RETURN_IF_ERROR(CheckActivation(op, o.activation(), out));
    KESTREL_RETURN_IF_ERROR(CheckRequant(op, "requant", o.requant(), out_channels, true, input_scale / Scale(T(out)),
                                         T(filter).quantization()->scale()));
    return CheckAccumulator(op, "filter", f.d[1] * f.d[2] * f.d[3], bias);
  }

  Status CheckPool2D(const OpRef& op, const fb::Pool2DOptions& o) const {
    const int32_t in = op.input(0), out = op.output();
    if (o.kind() != fb::PoolKind::MAXIMUM && o.kind() != fb::PoolKind::AVERAGE) {
      return OpError(op, "unknown pool kind %d", static_cast<int>(o.kind()));
    }
    if (o.filter_h() < 1 || o.filter_w() < 1 || int64_t{o.filter_h()} * o.filter_w() > kMaxPoolWindow) {
      return OpError(op, "filter %" PRId32 "x%" PRId32 ": sides must be >= 1 and the window at most 2^23 elements",
                     o.filter_h(), o.filter_w());
    }
    KESTREL_RETURN_IF_ERROR(CheckWindowGeometry(op, "filter", o.filter_h(), o.filter_w(), o.stride_h(), o.stride_w(),
                                                o.pad_top(), o.pad_bottom(), o.pad_left(), o.pad_right()));
    KESTREL_RETURN_IF_ERROR(ExpectActivationInput(op, "input", in));
    KESTREL_RETURN_IF_ERROR(ExpectImage(op, "input", in));
    KESTREL_RETURN_IF_ERROR(ExpectOutput(op, out));
    KESTREL_RETURN_IF_ERROR(ExpectImage(op, "output", out));
    const Dims x = DimsOf(T(in));
    Dims expected = x;
    expected.d[1] = PoolOutputSize(x.d[1], o.filter_h(), o.stride_h(), o.pad_top(), o.pad_bottom(), o.ceil_mode());
    expected.d[2] = PoolOutputSize(x.d[2], o.filter_w(), o.stride_w(), o.pad_left(), o.pad_right(), o.ceil_mode());
    if (expected.d[1] < 1 || expected.d[2] < 1) {
      return OpError(op, "the %" PRId32 "x%" PRId32 " filter does not fit the padded %lldx%lld input", o.filter_h(),
                     o.filter_w(), static_cast<long long>(x.d[1]), static_cast<long long>(x.d[2]));
    }
    KESTREL_RETURN_IF_ERROR(ExpectShape(op, "output", out, expected));
    return ExpectSameQuantization(op, "output", out, in, "pools keep the input's quantization");
  }

  Status CheckConcat(const OpRef& op, const fb::ConcatOptions& o) const {
    if (o.axis() != 3) return OpError(op, "axis = %" PRId32 ": only the channel axis (3) is supported", o.axis());
    const int32_t out = op.output();
    KESTREL_RETURN_IF_ERROR(ExpectOutput(op, out));
    KESTREL_RETURN_IF_ERROR(ExpectImage(op, "output", out));
    const Dims y = DimsOf(T(out));
    int64_t channels = 0;
    for (uint32_t i = 0; i < op.op->inputs()->size(); ++i) {
      const int32_t in = op.input(i);
      KESTREL_RETURN_IF_ERROR(ExpectActivationInput(op, "input", in));
      KESTREL_RETURN_IF_ERROR(ExpectImage(op, "input", in));
      const Dims x = DimsOf(T(in));
      if (x.d[1] != y.d[1] || x.d[2] != y.d[2]) {
        return OpError(op, "%s is %s, the output %s: inputs must match its height and width",
                       Operand(*this, "input", in).text, ShapeText(x).text, ShapeText(y).text);
      }
      KESTREL_RETURN_IF_ERROR(ExpectSameQuantization(op, "input", in, out, "concat inputs share its quantization"));
      channels += x.d[3];
    }
    if (channels != y.d[3]) {
      return OpError(op, "the inputs have %lld channels together, the output %lld", static_cast<long long>(channels),
                     static_cast<long long>(y.d[3]));
    }
    return Status::Ok();
  }

  Status CheckFullyConnected(const OpRef& op, const fb::FullyConnectedOptions& o) const {
    const int32_t in = op.input(0), weights = op.input(1), bias = op.input(2), out = op.output();
    KESTREL_RETURN_IF_ERROR(ExpectActivationInput(op, "input", in));
    KESTREL_RETURN_IF_ERROR(ExpectType(op, "input", in, fb::ElementType::INT8));
    KESTREL_RETURN_IF_ERROR(ExpectPerTensorQuantization(op, "input", in));
    KESTREL_RETURN_IF_ERROR(ExpectWeights(op, "weights", weights));
    const int64_t input_size = ElementCount(T(in));
    const Dims w = DimsOf(T(weights));
    if (w.rank != 2 || w.d[1] != input_size) {
      return OpError(op, "%s has shape %s, expected [outputs, %lld] for the input's %lld elements",
                     Operand(*this, "weights", weights).text, ShapeText(w).text, static_cast<long long>(input_size),
                     static_cast<long long>(input_size));
    }
    const int64_t outputs = w.d[0];
    const double input_scale = Scale(T(in));
    KESTREL_RETURN_IF_ERROR(ExpectBias(op, "bias", bias, outputs, input_scale, weights));
    KESTREL_RETURN_IF_ERROR(ExpectOutput(op, out));
    const fb::ElementType out_type = T(out).type();
    if (out_type != fb::ElementType::INT8 && out_type != fb::ElementType::INT32) {
      return OpError(op, "%s is %s, expected int8 or int32", Operand(*this, "output", out).text, TypeName(out_type));
    }
    KESTREL_RETURN_IF_ERROR(ExpectPerTensorQuantization(op, "output", out));
    Dims expected;
    expected.rank = 2;
    expected.d[0] = 1;
    expected.d[1] = outputs;
    KESTREL_RETURN_IF_ERROR(ExpectShape(op, "output", out, expected));
    KESTREL_RETURN_IF_ERROR(CheckActivation(op, o.activation(), out));
    KESTREL_RETURN_IF_ERROR(CheckRequant(op, "requant", o.requant(), outputs, true, input_scale / Scale(T(out)),
                                         T(weights).quantization()->scale()));
    return CheckAccumulator(op, "weights", input_size, bias);
  }

  Status CheckLstmCell(const OpRef& op, const fb::LstmCellOptions& o) {
    const int32_t x = op.input(0), wx = op.input(1), wh = op.input(2), bias = op.input(3);
    const int32_t h_state = op.input(4), c_state = op.input(5), out = op.output();
    KESTREL_RETURN_IF_ERROR(ExpectActivationInput(op, "x", x));
    KESTREL_RETURN_IF_ERROR(ExpectType(op, "x", x, fb::ElementType::INT8));
    KESTREL_RETURN_IF_ERROR(ExpectPerTensorQuantization(op, "x", x));
    const int64_t input_size = ElementCount(T(x));

    if (h_state == c_state) return OpError(op, "h_state and c_state are the same tensor");
    for (const int32_t state : {h_state, c_state}) {
      const char* role = state == h_state ? "h_state" : "c_state";
      if (!T(state).is_state()) return OpError(op, "%s is not marked is_state", Operand(*this, role, state).text);
      if (state_used_.Has(state)) {
        return OpError(op, "%s is already the state of another cell", Operand(*this, role, state).text);
      }
      KESTREL_RETURN_IF_ERROR(ExpectPerTensorQuantization(op, role, state));
      state_used_.Add(state);
    }
    KESTREL_RETURN_IF_ERROR(ExpectType(op, "h_state", h_state, fb::ElementType::INT8));
    KESTREL_RETURN_IF_ERROR(ExpectType(op, "c_state", c_state, fb::ElementType::INT16));
    const Dims h = DimsOf(T(h_state));
    if (h.rank != 2 || h.d[0] != 1) {
      return OpError(op, "%s has shape %s, expected [1, units]", Operand(*this, "h_state", h_state).text,
                     ShapeText(h).text);
    }
    const int64_t units = h.d[1];
    Dims state_shape = h;
    KESTREL_RETURN_IF_ERROR(ExpectShape(op, "c_state", c_state, state_shape));

    if (o.cell_integer_bits() < kernels::kMinCellIntegerBits || o.cell_integer_bits() > kernels::kMaxCellIntegerBits) {
      return OpError(op, "cell_integer_bits = %" PRId32 " outside %" PRId32 "..%" PRId32, o.cell_integer_bits(),
                     kernels::kMinCellIntegerBits, kernels::kMaxCellIntegerBits);
    }
    const double cell_scale = std::ldexp(1.0, -(15 - o.cell_integer_bits()));
    if (Scale(T(c_state)) != cell_scale) {
      return OpError(op, "%s has scale %g, cell_integer_bits %" PRId32 " needs 2^-%" PRId32,
                     Operand(*this, "c_state", c_state).text, static_cast<double>(Scale(T(c_state))),
                     o.cell_integer_bits(), 15 - o.cell_integer_bits());
    }

    KESTREL_RETURN_IF_ERROR(ExpectWeights(op, "input_weights", wx));
    KESTREL_RETURN_IF_ERROR(ExpectWeights(op, "recurrent_weights", wh));
    Dims expected;
    expected.rank = 2;
    expected.d[0] = 4 * units;
    expected.d[1] = input_size;
    KESTREL_RETURN_IF_ERROR(ExpectShape(op, "input_weights", wx, expected));
    expected.d[1] = units;
    KESTREL_RETURN_IF_ERROR(ExpectShape(op, "recurrent_weights", wh, expected));
    const double x_scale = Scale(T(x));
    const double h_scale = Scale(T(h_state));
    KESTREL_RETURN_IF_ERROR(ExpectBias(op, "bias", bias, 4 * units, x_scale, wx));

    KESTREL_RETURN_IF_ERROR(ExpectOutput(op, out));
    KESTREL_RETURN_IF_ERROR(ExpectType(op, "output", out, fb::ElementType::INT8));
    KESTREL_RETURN_IF_ERROR(ExpectShape(op, "output", out, state_shape));
    KESTREL_RETURN_IF_ERROR(ExpectPerTensorQuantization(op, "output", out));
    KESTREL_RETURN_IF_ERROR(ExpectSameQuantization(op, "output", out, h_state, "h keeps h_state's quantization"));

    // Gate pre-activations are Q3.12 (scale 2^-12); o * tanh(c) is Q0.30.
    const double gate_scale = std::ldexp(1.0, -12);
    KESTREL_RETURN_IF_ERROR(CheckRequant(op, "input_requant", o.input_requant(), 4 * units, false, x_scale / gate_scale,
                                         T(wx).quantization()->scale()));
    KESTREL_RETURN_IF_ERROR(CheckRequant(op, "recurrent_requant", o.recurrent_requant(), 4 * units, false,
                                         h_scale / gate_scale, T(wh).quantization()->scale()));
    KESTREL_RETURN_IF_ERROR(
        CheckRequant(op, "hidden_requant", o.hidden_requant(), 1, false, std::ldexp(1.0, -30) / h_scale, nullptr));
    KESTREL_RETURN_IF_ERROR(CheckAccumulator(op, "input_weights", input_size, bias));
    return CheckAccumulator(op, "recurrent_weights", units, -1);
  }

  Status CheckPoseOutput(const OpRef& op, const fb::PoseOutputOptions& o) const {
    const int32_t position = op.input(0), orientation = op.input(1), out = op.output();
    int64_t size = 3;
    for (const int32_t in : {position, orientation}) {
      const char* role = in == position ? "position" : "orientation";
      KESTREL_RETURN_IF_ERROR(ExpectActivationInput(op, role, in));
      KESTREL_RETURN_IF_ERROR(ExpectType(op, role, in, fb::ElementType::INT32));
      KESTREL_RETURN_IF_ERROR(ExpectPerTensorQuantization(op, role, in));
      Dims expected;
      expected.rank = 2;
      expected.d[0] = 1;
      expected.d[1] = size;
      KESTREL_RETURN_IF_ERROR(ExpectShape(op, role, in, expected));
      size = 4;
    }
    KESTREL_RETURN_IF_ERROR(ExpectOutput(op, out));
    KESTREL_RETURN_IF_ERROR(ExpectType(op, "output", out, fb::ElementType::INT32));
    Dims expected;
    expected.rank = 2;
    expected.d[0] = 1;
    expected.d[1] = kernels::kPoseOutputSize;
    KESTREL_RETURN_IF_ERROR(ExpectShape(op, "output", out, expected));
    const double position_scale = Scale(T(position));
    return CheckRequant(op, "position_requant", o.position_requant(), 1, false,
                        position_scale * std::ldexp(1.0, kernels::kPositionFractionBits), nullptr);
  }

  // The backbone ends at the feature, a vector.
  Status CheckFeature() const {
    const OperatorVector& backbone = *model_.backbone();
    const int32_t last = backbone.Get(backbone.size() - 1)->outputs()->Get(0);
    if (last != model_.feature_tensor()) {
      return Invalid("backbone ends with tensor %" PRId32 ", but feature_tensor is %" PRId32, last,
                     model_.feature_tensor());
    }
    const fb::Tensor& feature = T(last);
    const Dims f = DimsOf(feature);
    if (feature.type() != fb::ElementType::INT8 || f.d[f.rank - 1] != ElementCount(feature) ||
        (f.rank != 2 && f.rank != 4)) {
      return TensorError(last, "the feature is %s %s, expected int8 [1, C] or [1, 1, 1, C]", TypeName(feature.type()),
                         ShapeText(f).text);
    }
    return Status::Ok();
  }

  // The readout ends at the output tensor.
  Status CheckOutput() const {
    const OperatorVector& readout = *model_.head_readout();
    const int32_t pose = readout.Get(readout.size() - 1)->outputs()->Get(0);
    if (pose != model_.output_tensor()) {
      return Invalid("head_readout ends with tensor %" PRId32 ", but output_tensor is %" PRId32, pose,
                     model_.output_tensor());
    }
    return Status::Ok();
  }

  const uint8_t* data_;
  const fb::Model& model_;
  const PackedWeightsCheck packed_check_;
  TensorSet produced_;    // written by an operator so far
  TensorSet readable_;    // may be read by the current stage's next operator
  TensorSet state_used_;  // the state of some LSTM cell
};

// The top-level fields the checker assumes present, and the counts it assumes bounded.
Status CheckTopLevel(const fb::Model& model) {
  if (model.format_version() < Model::kOldestFormatVersion || model.format_version() > Model::kFormatVersion) {
    return Status::Error(
        model.format_version() > Model::kFormatVersion ? StatusCode::kUnsupported : StatusCode::kInvalidModel,
        "format_version %" PRIu32 ", this runtime reads versions %" PRIu32 "..%" PRIu32, model.format_version(),
        Model::kOldestFormatVersion, Model::kFormatVersion);
  }
  if (model.input() == nullptr) return Invalid("the input spec is missing");
  const uint32_t tensors = model.tensors() == nullptr ? 0 : model.tensors()->size();
  if (tensors < 1 || tensors > static_cast<uint32_t>(Model::kMaxTensors)) {
    return Invalid("%" PRIu32 " tensors, expected 1..%" PRId32, tensors, Model::kMaxTensors);
  }
  if (model.buffers() == nullptr || model.buffers()->size() < 1) {
    return Invalid("buffers are missing (buffers[0] is the empty buffer)");
  }
  uint32_t operators = 0;
  for (int s = 0; s < kStageCount; ++s) {
    const OperatorVector* list = OperatorList(model, static_cast<Stage>(s));
    if (list == nullptr || list->size() == 0) {
      if (static_cast<Stage>(s) == Stage::kRecurrent) continue;
      return Invalid("%s has no operators", StageName(static_cast<Stage>(s)));
    }
    operators += list->size();
  }
  if (operators > static_cast<uint32_t>(Model::kMaxOperators)) {
    return Invalid("%" PRIu32 " operators, at most %" PRId32 " are supported", operators, Model::kMaxOperators);
  }
  const int32_t count = static_cast<int32_t>(tensors);
  const int32_t roles[] = {model.input_tensor(), model.feature_tensor(), model.output_tensor()};
  const char* names[] = {"input_tensor", "feature_tensor", "output_tensor"};
  for (int i = 0; i < 3; ++i) {
    if (roles[i] < 0 || roles[i] >= count)
      return Invalid("%s = %" PRId32 " outside 0..%" PRId32, names[i], roles[i], count - 1);
  }
  if (model.sequence_length() < 1 || model.sequence_length() > Model::kMaxSequenceLength) {
    return Invalid("sequence_length = %" PRId32 " outside 1..%" PRId32, model.sequence_length(),
                   Model::kMaxSequenceLength);
  }
  if (const fb::PoseCovariance* covariance = model.pose_covariance()) {
    const flatbuffers::Vector<float>* lists[] = {covariance->position_variance(), covariance->orientation_variance()};
    const char* list_names[] = {"position_variance", "orientation_variance"};
    for (int i = 0; i < 2; ++i) {
      if (lists[i] == nullptr || lists[i]->size() != 3) {
        return Invalid("pose_covariance.%s has %" PRIu32 " values, expected 3", list_names[i],
                       lists[i] == nullptr ? 0u : lists[i]->size());
      }
      for (uint32_t k = 0; k < 3; ++k) {
        const float v = lists[i]->Get(k);
        if (!(v >= 0.0f && v <= 3.0e38f)) {  // also false for NaN
          return Invalid("pose_covariance.%s[%" PRIu32 "] = %g, expected a finite variance >= 0", list_names[i], k,
                         double(v));
        }
      }
    }
    if (covariance->held_out_frames() < 1) {
      return Invalid("pose_covariance.held_out_frames = %" PRId32 ", expected at least 1",
                     covariance->held_out_frames());
    }
  }
  return Status::Ok();
}

}  // namespace

uint32_t WeightsCrc(const fb::Model& model) {
  uint32_t crc = 0;
  if (model.buffers() == nullptr) return crc;  // refused by CheckTopLevel; the file CRC asks first
  for (const fb::Buffer* buffer : *model.buffers()) {
    if (buffer->data() != nullptr) crc = Crc32(buffer->data()->data(), buffer->data()->size(), crc);
  }
  return crc;
}

const uint8_t* FileCrcField(const uint8_t* data) {
  return flatbuffers::GetRoot<flatbuffers::Table>(data)->GetAddressOf(fb::Model::VT_FILE_CRC32);
}

namespace {

// Model.file_crc32 (schema/kestrel_model.fbs), before anything else reads a value: damage anywhere
// in a format-3 file is reported as such, not as whatever check the damaged value trips first.
Status CheckFileCrc(const uint8_t* data, size_t size, const fb::Model& root) {
  const uint8_t* field = FileCrcField(data);
  if (field == nullptr) {
    if (root.format_version() < Model::kFileCrcFormatVersion) return Status::Ok();  // weights only
    return Status::Error(StatusCode::kCorruptModel,
                         "model: format_version %" PRIu32
                         " requires file_crc32 and the file has none (its version, "
                         "its root table or the table's vtable is damaged)",
                         root.format_version());
  }
  const uint32_t crc = FileCrc32(data, size, static_cast<size_t>(field - data));
  const uint32_t stored = *root.file_crc32();
  if (crc == stored) return Status::Ok();
  // Whether the weights are among the damage decides the code, so that kCorruptWeights keeps its
  // meaning across formats.
  const bool weights_changed = WeightsCrc(root) != root.weights_crc32();
  return Status::Error(weights_changed ? StatusCode::kCorruptWeights : StatusCode::kCorruptModel,
                       "file CRC-32 is 0x%08" PRIx32 ", the model says 0x%08" PRIx32 " (%s)", crc, stored,
                       weights_changed ? "the weights' CRC-32 does not match either"
                                       : "the weights' CRC-32 matches: "
                                         "a byte outside them changed");
}

}  // namespace

Status VerifyModel(const uint8_t* data, size_t size, const LoadOptions& options, const fb::Model** model) {
  if (data == nullptr) return Status::Error(StatusCode::kInvalidArgument, "model: data is null");
  if (reinterpret_cast<uintptr_t>(data) % Model::kDataAlignment != 0) {
    return Status::Error(StatusCode::kInvalidArgument, "model: data at %p is not %zu-byte aligned",
                         static_cast<const void*>(data), Model::kDataAlignment);
  }
  if (size < 8) return Invalid("model: %zu bytes, too short for a FlatBuffer with an identifier", size);
  if (size >= FLATBUFFERS_MAX_BUFFER_SIZE) return Invalid("model: %zu bytes, FlatBuffers stop below 2 GiB", size);
  if (!fb::ModelBufferHasIdentifier(data)) {
    char found[5];
    for (int i = 0; i < 4; ++i) {
      const char c = static_cast<char>(data[4 + i]);
      found[i] = (c >= 0x20 && c < 0x7f) ? c : '?';
    }
    found[4] = '\0';
    return Invalid("model: file identifier '%s', expected '%s' (not a Kestrel model)", found, fb::ModelIdentifier());
  }
  flatbuffers::Verifier::Options verifier_options;
  verifier_options.max_depth = kMaxDepth;
  verifier_options.max_tables = kMaxTables;
  flatbuffers::Verifier verifier(data, size, verifier_options);
  if (!fb::VerifyModelBuffer(verifier)) {
    return Invalid(
        "model: FlatBuffers verification failed (an offset, size or alignment is out of bounds, or the "
        "nesting is deeper than %" PRIu32 " / more than %" PRIu32 " tables)",
        kMaxDepth, kMaxTables);
  }
  const fb::Model& root = *fb::GetModel(data);
  if (options.check_file_crc) KESTREL_RETURN_IF_ERROR(CheckFileCrc(data, size, root));
  KESTREL_RETURN_IF_ERROR(CheckTopLevel(root));
  // Damaged weights are reported as such, before the checks that read their values.
  if (options.check_weights_crc) {
    const uint32_t crc = WeightsCrc(root);
    if (crc != root.weights_crc32()) {
      return Status::Error(StatusCode::kCorruptWeights,
                           "weights CRC-32 is 0x%08" PRIx32 ", the model says 0x%08" PRIx32, crc, root.weights_crc32());
    }
  }
  // Without the CRC check the packed copies' bytes are not compared either (both check the
  // weights' integrity; packed_weights.h).
  const PackedWeightsCheck packed_check =
      options.check_weights_crc ? PackedWeightsCheck::kLayoutAndContent : PackedWeightsCheck::kLayoutOnly;
  KESTREL_RETURN_IF_ERROR(ModelChecker(data, root, packed_check).Run());
  *model = &root;
  return Status::Ok();
}

}  // namespace kestrel
