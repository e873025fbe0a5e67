#include "trainer/integer_reference/recording_session.h"

#include <cstring>

namespace kestrel::integer_reference {
namespace {

int64_t LoadElement(const uint8_t* p, fb::ElementType type) {
  switch (type) {
    case fb::ElementType::INT8:
      return static_cast<int8_t>(*p);
    case fb::ElementType::INT16: {
      int16_t v;
      std::memcpy(&v, p, 2);
      return v;
    }
    case fb::ElementType::INT32: {
      int32_t v;
      std::memcpy(&v, p, 4);
      return v;
    }
  }
  return 0;
}

SessionOptions Options(HeadMode mode, int window, kernels::KernelChoice kernels, WorkerPool* workers) {
  SessionOptions options;
  options.head_mode = mode;
  options.window_length = window;
  options.kernels = kernels;
  options.workers = workers;
  return options;
}

}  // namespace

std::vector<int64_t> ReadTensorValues(const fb::Tensor& tensor, const void* data, int32_t pixel_stride) {
  const fb::ElementType type = tensor.type();
  const size_t element = ElementBytes(type);
  const auto* bytes = static_cast<const uint8_t*>(data);
  const auto* shape = tensor.shape();
  std::vector<int64_t> out;
  if (shape->size() == 4 && pixel_stride > 0) {
    const int64_t pixels = int64_t{shape->Get(1)} * shape->Get(2);
    const int64_t channels = shape->Get(3);
    out.reserve(size_t(pixels * channels));
    for (int64_t p = 0; p < pixels; ++p) {
      for (int64_t c = 0; c < channels; ++c) out.push_back(LoadElement(bytes + (p * pixel_stride + c) * element, type));
    }
    return out;
  }
  const int64_t n = ElementCount(tensor);
  out.reserve(size_t(n));
  for (int64_t i = 0; i < n; ++i) out.push_back(LoadElement(bytes + i * element, type));
  return out;
}

RecordingSession::RecordingSession(const std::vector<uint8_t>& model_bytes, HeadMode mode, int window,
                                   kernels::KernelChoice kernels, WorkerPool* workers)
    : host_(model_bytes, Options(mode, window, kernels, workers), "recording session") {
  host_.session().set_observer(OperatorObserver{&RecordingSession::AfterOperator, this});
}

void RecordingSession::AfterOperator(void* context, Stage stage, int32_t op_index, int32_t output_tensor,
                                     const void* data, int32_t pixel_stride) {
  auto* self = static_cast<RecordingSession*>(context);
  // The planner may give the input's bytes to a later tensor: read it after the first operator.
  if (self->record_input_ && stage == Stage::kBackbone && op_index == 0) {
    const int32_t input = self->host_.model().input_tensor();
    self->tensors_[input] =
        ReadTensorValues(self->host_.model().tensor(input), self->host_.session().interpreter().tensor_data(input), 0);
  }
  self->tensors_[output_tensor] = ReadTensorValues(self->host_.model().tensor(output_tensor), data, pixel_stride);
}

std::array<int32_t, 7> RecordingSession::Push(const std::vector<int8_t>& input, Pose* pose) {
  tensors_.clear();
  Pose result;
  host::CheckStatus(host_.session().PushInput(input.data(), input.size(), &result), "running a frame");
  return Finish(result, pose);
}

std::array<int32_t, 7> RecordingSession::PushFrame(const Frame& frame, Pose* pose) {
  tensors_.clear();
  Pose result;
  record_input_ = true;
  const Status status = host_.session().Push(frame, &result);
  record_input_ = false;
  host::CheckStatus(status, "running a camera frame");
  return Finish(result, pose);
}

std::array<int32_t, 7> RecordingSession::Finish(const Pose& result, Pose* pose) {
  // State tensors change in place; the observer sees the operators' outputs only.
  for (int32_t i = 0; i < host_.model().tensor_count(); ++i) {
    if (host_.model().tensor(i).is_state()) {
      tensors_[i] = ReadTensorValues(host_.model().tensor(i), host_.session().interpreter().tensor_data(i), 0);
    }
  }
  if (pose != nullptr) *pose = result;
  std::array<int32_t, 7> raw;
  std::memcpy(raw.data(), result.raw, sizeof(result.raw));
  return raw;
}

void RecordingSession::Reset() { host_.session().Reset(); }

}  // namespace kestrel::integer_reference
