// The integer reference: executes an exported model's integer arithmetic with its own code.
//
// It is the "==" of the verification chain (docs/architecture.md): it produces the golden vectors and the
// runtime must equal it bit for bit on every layer. It therefore shares no kernel code with the
// runtime: every operator is written again here from docs/integer-arithmetic.md, as plain loops
// over int64 values, with the rounding rules expressed as floor divisions rather than the
// runtime's bit tricks. Only gemmlowp's fixed-point logistic and tanh are common to both: they
// are the definition of those two functions in the arithmetic contract.
//
// Host code: it allocates freely and throws std::runtime_error on a model it cannot run.
#ifndef KESTREL_TRAINER_INTEGER_REFERENCE_INTEGER_REFERENCE_H_
#define KESTREL_TRAINER_INTEGER_REFERENCE_INTEGER_REFERENCE_H_

#include <array>
#include <cstdint>
#include <deque>
#include <memory>
#include <vector>

#include "kestrel/schema/kestrel_model_generated.h"
#include "kestrel/session.h"  // HeadMode: the reference runs the runtime Session's two modes

namespace kestrel::integer_reference {

class IntegerReference {
 public:
  // `model_bytes` must hold a model the runtime accepts; the reference checks what it relies on.
  IntegerReference(std::vector<uint8_t> model_bytes, HeadMode mode, int window = 0);

  const fb::ModelT& model() const { return *model_; }
  int window() const { return window_; }

  // One frame: the int8 NHWC input tensor (what kestrel::Preprocess wrote) in, the pose out
  // (Q15.16 metres, Q1.30 quaternion). Afterwards tensor(i) holds every tensor's values as the
  // frame left them.
  std::array<int32_t, 7> Push(const std::vector<int8_t>& input);
  void Reset();

  // Values of tensor `index` after the last Push (empty for constants and unwritten tensors).
  const std::vector<int64_t>& tensor(int index) const { return values_.at(index); }

 private:
  void RunOperator(const fb::OperatorT& op);
  void RunConv2D(const fb::OperatorT& op);
  void RunPool2D(const fb::OperatorT& op);
  void RunConcat(const fb::OperatorT& op);
  void RunFullyConnected(const fb::OperatorT& op);
  void RunLstmCell(const fb::OperatorT& op);
  void RunPoseOutput(const fb::OperatorT& op);

  void ZeroState();
  // Values of input i of `op`, checked to be written already.
  const std::vector<int64_t>& input_values(const fb::OperatorT& op, size_t i) const;
  const fb::TensorT& tensor_def(int index) const;
  std::vector<int64_t> constant(int index) const;  // a constant tensor's values, decoded

  std::unique_ptr<fb::ModelT> model_;
  HeadMode mode_;
  int window_;
  std::vector<std::vector<int64_t>> values_;
  std::deque<std::vector<int64_t>> features_;  // the sliding window, oldest first
};

// The arithmetic primitives, exposed for the reference's own tests.
namespace arithmetic {
// round(a * b / 2^31), ties upwards, saturating the single overflow case (INT32_MIN squared).
int64_t RoundingDoublingHighMul(int64_t a, int64_t b);
// x / 2^exponent rounded half away from zero.
int64_t RoundingDivideByPowerOfTwo(int64_t x, int exponent);
// real multiplier * x for multiplier = M * 2^(shift - 31): saturating left shift, high multiply,
// rounding right shift.
int64_t MultiplyByQuantizedMultiplier(int64_t x, int64_t multiplier, int shift);
}  // namespace arithmetic

}  // namespace kestrel::integer_reference

#endif  // KESTREL_TRAINER_INTEGER_REFERENCE_INTEGER_REFERENCE_H_
