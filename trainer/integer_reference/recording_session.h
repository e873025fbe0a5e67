// A runtime Session that records every tensor a frame writes, for bit-exact comparisons with
// the integer reference (golden replay, `kestrel compare`). Host code: its session is a
// host::HostSession (its own model copy and arena), and it throws std::runtime_error with the
// runtime's message on any failure.
#ifndef KESTREL_TRAINER_INTEGER_REFERENCE_RECORDING_SESSION_H_
#define KESTREL_TRAINER_INTEGER_REFERENCE_RECORDING_SESSION_H_

#include <array>
#include <cstdint>
#include <map>
#include <memory>
#include <vector>

#include "kestrel/kernels/select.h"
#include "kestrel/model.h"
#include "kestrel/session.h"
#include "tools/host/host_session.h"
#include "trainer/integer_reference/integer_reference.h"

namespace kestrel::integer_reference {

class RecordingSession {
 public:
  // `window` 0: the model's sequence length. `kernels` and `workers` as in SessionOptions.
  RecordingSession(const std::vector<uint8_t>& model_bytes, HeadMode mode, int window,
                   kernels::KernelChoice kernels = kernels::KernelChoice::kAuto, WorkerPool* workers = nullptr);
  RecordingSession(const RecordingSession&) = delete;
  RecordingSession& operator=(const RecordingSession&) = delete;

  // One frame's int8 input tensor; returns the raw pose (Q15.16 metres, Q1.30 quaternion).
  std::array<int32_t, 7> Push(const std::vector<int8_t>& input, Pose* pose = nullptr);
  // One camera frame, preprocessed by the session through the model's InputSpec; the input
  // tensor it made is recorded with the rest.
  std::array<int32_t, 7> PushFrame(const Frame& frame, Pose* pose = nullptr);
  void Reset();

  // Every activation the last frame wrote (its last write, for the LSTM cells of a window) and
  // every state tensor after it, by tensor index, decoded densely (NHWC without slice strides).
  const std::map<int, std::vector<int64_t>>& tensors() const { return tensors_; }
  const Model& model() const { return host_.model(); }
  const kernels::KernelTable& kernel_table() const { return host_.session().kernel_table(); }

 private:
  // Records the state tensors and returns the raw pose.
  std::array<int32_t, 7> Finish(const Pose& result, Pose* pose);
  static void AfterOperator(void* context, Stage stage, int32_t op_index, int32_t output_tensor, const void* data,
                            int32_t pixel_stride);

  host::HostSession host_;
  std::map<int, std::vector<int64_t>> tensors_;
  bool record_input_ = false;  // PushFrame: the input tensor too, while the first operator has it
};

// Values of `tensor` at `data` (an NHWC view whose pixels are `pixel_stride` elements apart, or
// dense when pixel_stride is 0).
std::vector<int64_t> ReadTensorValues(const fb::Tensor& tensor, const void* data, int32_t pixel_stride);

}  // namespace kestrel::integer_reference

#endif  // KESTREL_TRAINER_INTEGER_REFERENCE_RECORDING_SESSION_H_
