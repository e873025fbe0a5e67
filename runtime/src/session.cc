#include "kestrel/session.h"

#include <cinttypes>
#include <cstring>

#include "kestrel/kernels/reference.h"
#include "kestrel/schema/kestrel_model_generated.h"

namespace kestrel {
namespace {

// Real value = scale * (q - zero_point), so 0 is the zero point.
void FillWithZeroPoint(uint8_t* data, const fb::Tensor& tensor) {
  const int32_t zero_point = tensor.quantization()->zero_point()->Get(0);
  const int64_t count = ElementCount(tensor);
  if (tensor.type() == fb::ElementType::INT8) {
    std::memset(data, static_cast<int8_t>(zero_point), static_cast<size_t>(count));
  } else {
    std::memset(data, 0, TensorBytes(tensor));  // int16 / int32 zero points are 0
  }
}

// The planner options for `options` once its kernel table is chosen.
PlanOptions PlanOptionsWith(const Model& model, const SessionOptions& options, const kernels::KernelTable& table) {
  PlanOptions plan;
  if (model.has_recurrent_head() && options.head_mode == HeadMode::kSlidingWindow) {
    plan.window_length = options.window_length > 0 ? options.window_length : model.fb().sequence_length();
  }
  plan.scratch = table.scratch;
  plan.threads = options.workers != nullptr ? options.workers->thread_count() : 1;
  return plan;
}

}  // namespace

Status Session::PlanOptionsFor(const Model& model, const SessionOptions& options, PlanOptions* plan) {
  const kernels::KernelTable* table = nullptr;
  KESTREL_RETURN_IF_ERROR(kernels::SelectKernels(options.kernels, &table));
  *plan = PlanOptionsWith(model, options, *table);
  return Status::Ok();
}

Status Session::Measure(const Model& model, const SessionOptions& options, uint8_t* scratch, size_t scratch_size,
                        MemoryReport* report) {
  if (!model.loaded()) return Status::Error(StatusCode::kInvalidArgument, "session: the model is not loaded");
  PlanOptions plan;
  KESTREL_RETURN_IF_ERROR(PlanOptionsFor(model, options, &plan));
  return MemoryPlan::Measure(model, plan, scratch, scratch_size, report);
}

Status Session::Init(const Model& model, const SessionOptions& options, uint8_t* arena, size_t arena_size) {
  model_ = nullptr;
  if (!model.loaded()) return Status::Error(StatusCode::kInvalidArgument, "session: the model is not loaded");
  if (options.head_mode != HeadMode::kCarriedState && options.head_mode != HeadMode::kSlidingWindow) {
    return Status::Error(StatusCode::kInvalidArgument, "session: unknown head mode %d",
                         static_cast<int>(options.head_mode));
  }
  if (options.window_length < 0 || options.window_length > Model::kMaxSequenceLength) {
    return Status::Error(StatusCode::kInvalidArgument, "session: window_length %" PRId32 " outside 0..%" PRId32,
                         options.window_length, Model::kMaxSequenceLength);
  }
  const kernels::KernelTable* table = nullptr;
  KESTREL_RETURN_IF_ERROR(kernels::SelectKernels(options.kernels, &table));
  KESTREL_RETURN_IF_ERROR(plan_.Create(model, PlanOptionsWith(model, options, *table), arena, arena_size));
  kernels_ = table;
  interpreter_.Init(model, plan_, *table, options.workers);
  transform_ = ModelInputTransform(model);
  head_mode_ = options.head_mode;
  model_ = &model;
  variances_ = model.pose_variances();
  reset_counter_ = 0;
  ClearHistory();
  return Status::Ok();
}

void Session::ZeroState() {
  for (int32_t i = 0; i < model_->tensor_count(); ++i) {
    const fb::Tensor& t = model_->tensor(i);
    uint8_t* data = plan_.tensor_data(i);
    if (t.is_state() && data != nullptr) FillWithZeroPoint(data, t);
  }
}

void Session::ClearHistory() {
  ZeroState();
  window_next_ = 0;
  window_count_ = 0;
}

void Session::Reset() {
  if (model_ == nullptr) return;
  ClearHistory();
  ++reset_counter_;
}

Status Session::Push(const Frame& frame, int64_t timestamp_us, Pose* pose) {
  if (model_ == nullptr) return Status::Error(StatusCode::kInvalidArgument, "session: Init has not succeeded");
  if (pose == nullptr) return Status::Error(StatusCode::kInvalidArgument, "session: pose is null");
  const int32_t input = model_->input_tensor();
  KESTREL_RETURN_IF_ERROR(Preprocess(frame, transform_, CropOffset(),
                                     reinterpret_cast<int8_t*>(plan_.tensor_data(input)),
                                     TensorBytes(model_->tensor(input)), interpreter_.workers()));
  RunNetwork(timestamp_us, pose);
  return Status::Ok();
}

Status Session::PushInput(const int8_t* input, size_t size, int64_t timestamp_us, Pose* pose) {
  if (model_ == nullptr) return Status::Error(StatusCode::kInvalidArgument, "session: Init has not succeeded");
  if (pose == nullptr) return Status::Error(StatusCode::kInvalidArgument, "session: pose is null");
  const int32_t index = model_->input_tensor();
  const size_t bytes = TensorBytes(model_->tensor(index));
  if (input == nullptr || size != bytes) {
    return Status::Error(StatusCode::kInvalidArgument, "session: input has %zu bytes, the model's input needs %zu",
                         input == nullptr ? size_t{0} : size, bytes);
  }
  std::memcpy(plan_.tensor_data(index), input, bytes);
  RunNetwork(timestamp_us, pose);
  return Status::Ok();
}

void Session::RunNetwork(int64_t timestamp_us, Pose* pose) {
  interpreter_.RunStage(Stage::kBackbone);
  if (model_->has_recurrent_head()) {
    if (head_mode_ == HeadMode::kCarriedState) {
      interpreter_.RunStage(Stage::kRecurrent);
    } else {
      const int32_t window = plan_.window_length();
      uint8_t* feature = plan_.tensor_data(model_->feature_tensor());
      const size_t feature_bytes = TensorBytes(model_->tensor(model_->feature_tensor()));
      uint8_t* ring = plan_.window_data();
      std::memcpy(ring + size_t(window_next_) * feature_bytes, feature, feature_bytes);
      window_next_ = (window_next_ + 1) % window;
      if (window_count_ < window) ++window_count_;
      ZeroState();
      // Oldest first; the last one copied back is the current frame's own feature.
      for (int32_t k = 0; k < window_count_; ++k) {
        const int32_t slot = (window_next_ - window_count_ + k + window) % window;
        std::memcpy(feature, ring + size_t(slot) * feature_bytes, feature_bytes);
        interpreter_.RunStage(Stage::kRecurrent);
      }
    }
  }
  interpreter_.RunStage(Stage::kReadout);
  const auto* raw = reinterpret_cast<const int32_t*>(plan_.tensor_data(model_->output_tensor()));
  for (int i = 0; i < kernels::kPoseOutputSize; ++i) pose->raw[i] = raw[i];
  for (int i = 0; i < 3; ++i)
    pose->position[i] = static_cast<float>(raw[i]) / float(1 << kernels::kPositionFractionBits);
  for (int i = 0; i < 4; ++i) {
    pose->orientation[i] = static_cast<float>(raw[3 + i]) / float(1 << kernels::kQuaternionFractionBits);
  }
  pose->timestamp_us = timestamp_us;
  pose->reset_counter = reset_counter_;
  pose->covariance_known = variances_.known;
  for (int i = 0; i < 3; ++i) {
    pose->position_variance[i] = variances_.position[i];
    pose->orientation_variance[i] = variances_.orientation[i];
  }
}

}  // namespace kestrel
