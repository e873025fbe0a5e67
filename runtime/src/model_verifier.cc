#include "model_verifier.h"

#include <cinttypes>
#include <cmath>
#include <cstdarg>
#include <cstdio>
#include <cstring>

#include "check_support.h"
#include "kestrel/crc32.h"
#include "kestrel/packed_weights.h"
#include "kestrel/preprocess.h"
#include "ops/operator_checker.h"

namespace kestrel {
namespace {

using check::Dims;
using check::DimsOf;
using check::FloatVector;
using check::Invalid;
using check::IsPerTensor;
using check::kMaxDimension;
using check::OperatorVector;
using check::Scale;
using check::ShapeText;
using check::TypeName;
using check::ZeroPoint;

constexpr uint32_t kMaxDepth = 16;  // Model > Operator > options > Requantization > vector
constexpr uint32_t kMaxTables = 1u << 18;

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
    operators_.AllowReading(model_.input_tensor());
    KESTREL_RETURN_IF_ERROR(operators_.CheckStage(Stage::kBackbone));
    KESTREL_RETURN_IF_ERROR(CheckFeature());
    KESTREL_RETURN_IF_ERROR(operators_.CheckStage(Stage::kRecurrent));
    KESTREL_RETURN_IF_ERROR(operators_.CheckStage(Stage::kReadout));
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

  // --- messages -------------------------------------------------------------------------------

  Status TensorError(int32_t index, const char* format, ...) const __attribute__((format(printf, 3, 4))) {
    char prefix[80];
    std::snprintf(prefix, sizeof prefix, "tensor %" PRId32 " '%s': ", index,
                  check::PrintableName(T(index).name()).text);
    va_list args;
    va_start(args, format);
    Status status = check::ErrorWithPrefix(StatusCode::kInvalidModel, prefix, format, args);
    va_end(args);
    return status;
  }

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
  ops::OperatorChecker operators_{model_};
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
    const OperatorVector* list = check::OperatorList(model, static_cast<Stage>(s));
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
