// What the model verifier (model_verifier.cc) and the operators' checks (ops/) share: bounded
// text for messages, tensor sets and shapes without a heap, and the accessors of a tensor that
// passed the tensor checks. Internal to the runtime.
#ifndef KESTREL_SRC_CHECK_SUPPORT_H_
#define KESTREL_SRC_CHECK_SUPPORT_H_

#include <cinttypes>
#include <cstdarg>
#include <cstdint>
#include <cstdio>
#include <cstring>

#include "kestrel/model.h"
#include "kestrel/schema/kestrel_model_generated.h"

namespace kestrel::check {

using FloatVector = flatbuffers::Vector<float>;
using OperatorVector = flatbuffers::Vector<flatbuffers::Offset<fb::Operator>>;

constexpr int32_t kMaxDimension = 1 << 24;
constexpr uint32_t kNameChars = 32;

// A name from the file in a form safe to print: printable ASCII, at most kNameChars characters.
struct PrintableName {
  char text[kNameChars + 4];
  explicit PrintableName(const flatbuffers::String* name);
};

Status ErrorWithPrefix(StatusCode code, const char* prefix, const char* format, va_list args);
Status Invalid(const char* format, ...) __attribute__((format(printf, 1, 2)));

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
  explicit ShapeText(const Dims& dims);
};

const char* TypeName(fb::ElementType type);  // "int8", "int16", "int32"

// A stage's operator list; nullptr where the file has none.
const OperatorVector* OperatorList(const fb::Model& model, Stage stage);

// Accessors of a tensor that passed the tensor checks (shape rank 1..4, quantization consistent).
inline Dims DimsOf(const fb::Tensor& t) {
  Dims dims;
  dims.rank = static_cast<int32_t>(t.shape()->size());
  for (int32_t i = 0; i < dims.rank; ++i) dims.d[i] = t.shape()->Get(static_cast<uint32_t>(i));
  return dims;
}
inline float Scale(const fb::Tensor& t, int64_t channel = 0) {
  const FloatVector* scale = t.quantization()->scale();
  return scale->Get(scale->size() == 1 ? 0 : static_cast<uint32_t>(channel));
}
inline int32_t ZeroPoint(const fb::Tensor& t) { return t.quantization()->zero_point()->Get(0); }
inline bool IsPerTensor(const fb::Tensor& t) {
  return t.quantization() != nullptr && t.quantization()->channel_axis() == -1;
}

}  // namespace kestrel::check

#endif  // KESTREL_SRC_CHECK_SUPPORT_H_
