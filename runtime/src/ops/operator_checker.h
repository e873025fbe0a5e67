// The checks every operator's own checks build on (ops/<operator>.cc): operand roles
// (activation, weights, bias, state), quantization and requantization rules, window geometry and
// accumulator bounds, with messages that name the stage, operator, operand and tensor at fault.
// It walks a stage's operators and keeps which tensors are written and readable so far. Internal
// to the runtime; used only by the model verifier, after FlatBuffers' Verifier and the tensor
// checks.
#ifndef KESTREL_SRC_OPS_OPERATOR_CHECKER_H_
#define KESTREL_SRC_OPS_OPERATOR_CHECKER_H_

#include <cstdint>

#include "check_support.h"
#include "kestrel/model.h"
#include "kestrel/schema/kestrel_model_generated.h"

namespace kestrel::ops {

using check::Dims;
using check::DimsOf;
using check::FloatVector;
using check::IsPerTensor;
using check::kMaxDimension;
using check::Scale;
using check::ShapeText;
using check::TypeName;
using check::ZeroPoint;

// One operator being checked, for messages: "backbone[3] 'conv2' (Conv2D): ...".
struct OpRef {
  Stage stage;
  int32_t index;
  const fb::Operator* op;
  int32_t input(uint32_t i) const { return op->inputs()->Get(i); }
  int32_t output() const { return op->outputs()->Get(0); }
};

class OperatorChecker {
 public:
  explicit OperatorChecker(const fb::Model& model) : model_(model) {}

  // The model input is readable from the first backbone operator on.
  void AllowReading(int32_t tensor) { readable_.Add(tensor); }
  // Every operator of `stage`, in order: the checks common to all operators, then its own
  // (ops/operator.h), then the single-writer rule for its output.
  Status CheckStage(Stage stage);

  int32_t TensorCount() const { return static_cast<int32_t>(model_.tensors()->size()); }
  const fb::Tensor& T(int32_t index) const { return *model_.tensors()->Get(static_cast<uint32_t>(index)); }

  Status OpError(const OpRef& op, const char* format, ...) const __attribute__((format(printf, 3, 4)));

  // Names an operand in an operator message: "filter 'conv1/w' (tensor 5)".
  struct Operand {
    char text[72];
    Operand(const OperatorChecker& checker, const char* role, int32_t index);
  };

  Status ExpectActivationInput(const OpRef& op, const char* role, int32_t index) const;

  Status ExpectOutput(const OpRef& op, int32_t index) const;

  Status ExpectConstant(const OpRef& op, const char* role, int32_t index) const;

  Status ExpectType(const OpRef& op, const char* role, int32_t index, fb::ElementType type) const;

  Status ExpectShape(const OpRef& op, const char* role, int32_t index, const Dims& expected) const;

  Status ExpectPerTensorQuantization(const OpRef& op, const char* role, int32_t index) const;

  // An int8 NHWC activation with batch 1 and one scale and zero point.
  Status ExpectImage(const OpRef& op, const char* role, int32_t index) const;

  Status ExpectSameQuantization(const OpRef& op, const char* role, int32_t index, int32_t reference,
                                const char* rule) const;

  // int8 weights, symmetric per output channel (axis 0) or per tensor, values in [-127, 127].
  Status ExpectWeights(const OpRef& op, const char* role, int32_t index) const;

  // int32 bias [channels] with scale input_scale * weight_scale[c] and zero point 0.
  Status ExpectBias(const OpRef& op, const char* role, int32_t index, int64_t channels, double input_scale,
                    int32_t weights) const;

  int64_t MaxAbsBias(int32_t index) const;

  // A dot product of `terms` products of (int8 - zero point) and int8 weights, plus the bias.
  Status CheckAccumulator(const OpRef& op, const char* what, int64_t terms, int32_t bias) const;

  // Requantization pairs for `channels` outputs; channel c must realise
  //   real multiplier = factor * channel_scales[c]      (channel_scales null: factor alone)
  // within kMultiplierTolerance. One pair for all channels is accepted where `allow_single`.
  Status CheckRequant(const OpRef& op, const char* field, const fb::Requantization* r, int64_t channels,
                      bool allow_single, double factor, const FloatVector* channel_scales) const;

  // Fused activation: ReLU only where the output is an int8 activation that can represent more
  // than zero (its zero point is not the top of the range).
  Status CheckActivation(const OpRef& op, fb::Activation activation, int32_t output) const;

  Status CheckWindowGeometry(const OpRef& op, const char* what, int32_t window_h, int32_t window_w, int32_t stride_h,
                             int32_t stride_w, int32_t pad_top, int32_t pad_bottom, int32_t pad_left,
                             int32_t pad_right) const;

  // Marks `index` as the state of this operator; a state tensor belongs to one operator only.
  Status ClaimState(const OpRef& op, const char* role, int32_t index);

 private:
  Status CheckOperator(const OpRef& op, bool last_in_stage);

  const fb::Model& model_;
  check::TensorSet produced_;    // written by an operator so far
  check::TensorSet readable_;    // may be read by the current stage's next operator
  check::TensorSet state_used_;  // the state of some operator
};

}  // namespace kestrel::ops

#endif  // KESTREL_SRC_OPS_OPERATOR_CHECKER_H_
