#include "trainer/integer_reference/recording_session.h"

#include <cstring>
#include <stdexcept>
#include <string>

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

void Check(const Status& status, const char* what) {
  if (!status.ok()) {
    throw std::runtime_error(std::string(what) + ": " + StatusCodeName(status.code()) + ": " + status.message());
  }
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
    : bytes_(model_bytes) {
  Check(model_.Load(bytes_.data(), bytes_.size()), "the model does not load");
  SessionOptions options;
  options.head_mode = mode;
  options.window_length = window;
  options.kernels = kernels;
  options.workers = workers;
  std::vector<uint8_t> scratch(MemoryPlan::BookkeepingBytes(model_));
  MemoryReport need;
  Check(Session::Measure(model_, options, scratch.data(), scratch.size(), &need), "planning the arena");
  arena_ = model_file::AlignedBytes(need.arena_bytes);
  Check(session_.Init(model_, options, arena_.data(), arena_.size()), "starting the session");
  session_.set_observer(OperatorObserver{&RecordingSession::AfterOperator, this});
}

void RecordingSession::AfterOperator(void* context, Stage stage, int32_t op_index, int32_t output_tensor,
                                     const void* data, int32_t pixel_stride) {
  auto* self = static_cast<RecordingSession*>(context);
  // The planner may give the input's bytes to a later tensor: read it after the first operator.
  if (self->record_input_ && stage == Stage::kBackbone && op_index == 0) {
    const int32_t input = self->model_.input_tensor();
    self->tensors_[input] =
        ReadTensorValues(self->model_.tensor(input), self->session_.interpreter().tensor_data(input), 0);
  }
  self->tensors_[output_tensor] = ReadTensorValues(self->model_.tensor(output_tensor), data, pixel_stride);
}

std::array<int32_t, 7> RecordingSession::Push(const std::vector<int8_t>& input, Pose* pose) {
  tensors_.clear();
  Pose result;
  Check(session_.PushInput(input.data(), input.size(), &result), "running a frame");
  return Finish(result, pose);
}

std::array<int32_t, 7> RecordingSession::PushFrame(const Frame& frame, Pose* pose) {
  tensors_.clear();
  Pose result;
  record_input_ = true;
  const Status status = session_.Push(frame, &result);
  record_input_ = false;
  Check(status, "running a camera frame");
  return Finish(result, pose);
}

std::array<int32_t, 7> RecordingSession::Finish(const Pose& result, Pose* pose) {
  // State tensors change in place; the observer sees the operators' outputs only.
  for (int32_t i = 0; i < model_.tensor_count(); ++i) {
    if (model_.tensor(i).is_state()) {
      tensors_[i] = ReadTensorValues(model_.tensor(i), session_.interpreter().tensor_data(i), 0);
    }
  }
  if (pose != nullptr) *pose = result;
  std::array<int32_t, 7> raw;
  std::memcpy(raw.data(), result.raw, sizeof(result.raw));
  return raw;
}

void RecordingSession::Reset() { session_.Reset(); }

}  // namespace kestrel::integer_reference
