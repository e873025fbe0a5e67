// The C API (kestrel/kestrel.h) over kestrel::Model and kestrel::Session. The objects are
// constructed with placement new in the caller's memory; nothing is allocated.
#include "kestrel/kestrel.h"

#include <cstdint>
#include <cstdio>
#include <new>

#include "kestrel/memory_planner.h"
#include "kestrel/model.h"
#include "kestrel/session.h"

struct kestrel_model {
  kestrel::Model model;
};

struct kestrel_session {
  kestrel::Session session;
};

namespace {

static_assert(KESTREL_MESSAGE_CAPACITY == kestrel::Status::kMessageCapacity, "message capacities differ");
static_assert(KESTREL_ALIGNMENT == kestrel::MemoryPlan::kAlignment &&
                  KESTREL_ALIGNMENT == kestrel::Model::kDataAlignment,
              "alignments differ");
static_assert(alignof(kestrel_model) <= KESTREL_ALIGNMENT && alignof(kestrel_session) <= KESTREL_ALIGNMENT,
              "an object needs more than KESTREL_ALIGNMENT");
constexpr bool SameValue(kestrel_kernels c, kestrel::kernels::KernelChoice cpp) { return int(c) == int(cpp); }
static_assert(SameValue(KESTREL_KERNELS_AUTO, kestrel::kernels::KernelChoice::kAuto) &&
                  SameValue(KESTREL_KERNELS_REFERENCE, kestrel::kernels::KernelChoice::kReference) &&
                  SameValue(KESTREL_KERNELS_AVX2, kestrel::kernels::KernelChoice::kAvx2) &&
                  SameValue(KESTREL_KERNELS_AVX512_VNNI, kestrel::kernels::KernelChoice::kAvx512Vnni) &&
                  SameValue(KESTREL_KERNELS_NEON, kestrel::kernels::KernelChoice::kNeon) &&
                  SameValue(KESTREL_KERNELS_NEON_DOT, kestrel::kernels::KernelChoice::kNeonDot),
              "kestrel_kernels and KernelChoice differ");
static_assert(int(KESTREL_PIXEL_RGB888) == int(kestrel::PixelFormat::kRgb888) &&
                  int(KESTREL_PIXEL_BGR888) == int(kestrel::PixelFormat::kBgr888) &&
                  int(KESTREL_PIXEL_GRAY8) == int(kestrel::PixelFormat::kGray8) &&
                  int(KESTREL_PIXEL_NV12) == int(kestrel::PixelFormat::kNv12) &&
                  int(KESTREL_PIXEL_NV21) == int(kestrel::PixelFormat::kNv21) &&
                  int(KESTREL_PIXEL_I420) == int(kestrel::PixelFormat::kI420) &&
                  int(KESTREL_PIXEL_YUYV) == int(kestrel::PixelFormat::kYuyv) &&
                  int(KESTREL_PIXEL_UYVY) == int(kestrel::PixelFormat::kUyvy) &&
                  KESTREL_PIXEL_UYVY + 1 == kestrel::kPixelFormatCount,
              "kestrel_pixel_format and PixelFormat differ");
static_assert(int(KESTREL_YUV_BT601_LIMITED) == int(kestrel::YuvEncoding::kBt601Limited) &&
                  int(KESTREL_YUV_BT601_FULL) == int(kestrel::YuvEncoding::kBt601Full) &&
                  int(KESTREL_YUV_BT709_LIMITED) == int(kestrel::YuvEncoding::kBt709Limited) &&
                  int(KESTREL_YUV_BT709_FULL) == int(kestrel::YuvEncoding::kBt709Full),
              "kestrel_yuv_encoding and YuvEncoding differ");

// The session object's bytes, rounded up so that the arena after it is aligned.
constexpr size_t kSessionObjectBytes =
    (sizeof(kestrel_session) + KESTREL_ALIGNMENT - 1) / KESTREL_ALIGNMENT * KESTREL_ALIGNMENT;

kestrel_status_code CodeOf(kestrel::StatusCode code) {
  switch (code) {
    case kestrel::StatusCode::kOk:
      return KESTREL_OK;
    case kestrel::StatusCode::kInvalidArgument:
      return KESTREL_INVALID_ARGUMENT;
    case kestrel::StatusCode::kInvalidModel:
      return KESTREL_INVALID_MODEL;
    case kestrel::StatusCode::kCorruptWeights:
      return KESTREL_CORRUPT_WEIGHTS;
    case kestrel::StatusCode::kUnsupported:
      return KESTREL_UNSUPPORTED;
    case kestrel::StatusCode::kArenaTooSmall:
      return KESTREL_BUFFER_TOO_SMALL;
    case kestrel::StatusCode::kInternal:
      return KESTREL_INTERNAL;
    case kestrel::StatusCode::kCorruptModel:
      return KESTREL_CORRUPT_MODEL;
  }
  return KESTREL_INTERNAL;
}

// Reports `result` through the optional out-parameter and returns its code.
kestrel_status_code Report(const kestrel::Status& result, kestrel_status* status) {
  const kestrel_status_code code = CodeOf(result.code());
  if (status != nullptr) {
    status->code = code;
    std::snprintf(status->message, sizeof(status->message), "%s", result.message());
  }
  return code;
}

bool Aligned(const void* pointer) { return reinterpret_cast<uintptr_t>(pointer) % KESTREL_ALIGNMENT == 0; }

kestrel::Status CheckMemory(const char* what, const void* memory, size_t size, size_t need) {
  if (memory == nullptr) return kestrel::Status::Error(kestrel::StatusCode::kInvalidArgument, "%s is null", what);
  if (!Aligned(memory)) {
    return kestrel::Status::Error(kestrel::StatusCode::kInvalidArgument, "%s is not %d-byte aligned", what,
                                  KESTREL_ALIGNMENT);
  }
  if (size < need) {
    return kestrel::Status::Error(kestrel::StatusCode::kArenaTooSmall, "%s has %zu bytes, it needs %zu", what, size,
                                  need);
  }
  return kestrel::Status::Ok();
}

// A value outside the C enums becomes one outside the C++ enums, which Session::Init,
// SelectKernels and Preprocess reject with a message.
constexpr uint8_t kUnknownEnumValue = 0xFF;

kestrel::HeadMode HeadModeOf(int32_t mode) {
  if (mode == KESTREL_HEAD_SLIDING_WINDOW) return kestrel::HeadMode::kSlidingWindow;
  if (mode == KESTREL_HEAD_CARRIED_STATE) return kestrel::HeadMode::kCarriedState;
  return static_cast<kestrel::HeadMode>(kUnknownEnumValue);
}

// kestrel_pixel_format and kestrel_yuv_encoding have the C++ enums' values (static_asserts above).
kestrel::PixelFormat PixelFormatOf(int32_t format) {
  if (format < KESTREL_PIXEL_RGB888 || format > KESTREL_PIXEL_UYVY) {
    return static_cast<kestrel::PixelFormat>(kUnknownEnumValue);
  }
  return static_cast<kestrel::PixelFormat>(format);
}

kestrel::YuvEncoding YuvEncodingOf(int32_t encoding) {
  if (encoding < KESTREL_YUV_BT601_LIMITED || encoding > KESTREL_YUV_BT709_FULL) {
    return static_cast<kestrel::YuvEncoding>(kUnknownEnumValue);
  }
  return static_cast<kestrel::YuvEncoding>(encoding);
}

// kestrel_kernels has KernelChoice's values (static_assert above).
kestrel::kernels::KernelChoice KernelChoiceOf(int32_t kernels) {
  if (kernels < KESTREL_KERNELS_AUTO || kernels > KESTREL_KERNELS_NEON_DOT) {
    return static_cast<kestrel::kernels::KernelChoice>(kUnknownEnumValue);
  }
  return static_cast<kestrel::kernels::KernelChoice>(kernels);
}

kestrel::SessionOptions SessionOptionsOf(const kestrel_session_options* options) {
  const kestrel_session_options c = options != nullptr ? *options : kestrel_session_default_options();
  kestrel::SessionOptions result;
  result.head_mode = HeadModeOf(c.head_mode);
  result.window_length = c.window_length;
  result.kernels = KernelChoiceOf(c.kernels);
  return result;
}

}  // namespace

extern "C" {

const char* kestrel_status_code_name(kestrel_status_code code) {
  switch (code) {
    case KESTREL_OK:
      return "ok";
    case KESTREL_INVALID_ARGUMENT:
      return "invalid argument";
    case KESTREL_INVALID_MODEL:
      return "invalid model";
    case KESTREL_CORRUPT_WEIGHTS:
      return "corrupt weights";
    case KESTREL_UNSUPPORTED:
      return "unsupported";
    case KESTREL_BUFFER_TOO_SMALL:
      return "buffer too small";
    case KESTREL_INTERNAL:
      return "internal";
    case KESTREL_CORRUPT_MODEL:
      return "corrupt model";
  }
  return "unknown";
}

size_t kestrel_model_object_size(void) { return sizeof(kestrel_model); }

kestrel_status_code kestrel_model_load(void* memory, size_t memory_size, const uint8_t* data, size_t size,
                                       kestrel_model** model, kestrel_status* status) {
  if (model == nullptr) {
    return Report(kestrel::Status::Error(kestrel::StatusCode::kInvalidArgument, "model_load: model is null"), status);
  }
  *model = nullptr;
  const kestrel::Status memory_ok = CheckMemory("model_load: memory", memory, memory_size, sizeof(kestrel_model));
  if (!memory_ok.ok()) return Report(memory_ok, status);
  kestrel_model* object = ::new (memory) kestrel_model();
  const kestrel::Status loaded = object->model.Load(data, size);
  if (loaded.ok()) *model = object;
  return Report(loaded, status);
}

void kestrel_model_input_shape(const kestrel_model* model, int32_t* width, int32_t* height, int32_t* channels) {
  const kestrel::InputTransform transform = kestrel::ModelInputTransform(model->model);
  *width = transform.width;
  *height = transform.height;
  *channels = kestrel::OutputChannels(transform);
}

kestrel_status_code kestrel_model_reverify(const kestrel_model* model, kestrel_status* status) {
  return Report(model->model.Reverify(), status);
}

kestrel_session_options kestrel_session_default_options(void) {
  kestrel_session_options options;
  options.head_mode = KESTREL_HEAD_SLIDING_WINDOW;
  options.window_length = 0;
  options.kernels = KESTREL_KERNELS_AUTO;
  return options;
}

size_t kestrel_session_scratch_size(const kestrel_model* model) {
  return kestrel::MemoryPlan::BookkeepingBytes(model->model);
}

kestrel_status_code kestrel_session_get_buffer_size(const kestrel_model* model, const kestrel_session_options* options,
                                                    void* scratch, size_t scratch_size, size_t* buffer_size,
                                                    kestrel_status* status) {
  if (model == nullptr || buffer_size == nullptr) {
    return Report(kestrel::Status::Error(kestrel::StatusCode::kInvalidArgument,
                                         "session_get_buffer_size: model or buffer_size is null"),
                  status);
  }
  kestrel::MemoryReport report;
  const kestrel::Status measured = kestrel::Session::Measure(model->model, SessionOptionsOf(options),
                                                             static_cast<uint8_t*>(scratch), scratch_size, &report);
  *buffer_size = measured.ok() ? kSessionObjectBytes + report.arena_bytes : 0;
  return Report(measured, status);
}

kestrel_status_code kestrel_session_init(const kestrel_model* model, const kestrel_session_options* options,
                                         void* buffer, size_t buffer_size, kestrel_session** session,
                                         kestrel_status* status) {
  if (model == nullptr || session == nullptr) {
    return Report(
        kestrel::Status::Error(kestrel::StatusCode::kInvalidArgument, "session_init: model or session is null"),
        status);
  }
  *session = nullptr;
  const kestrel::Status memory_ok = CheckMemory("session_init: buffer", buffer, buffer_size, kSessionObjectBytes);
  if (!memory_ok.ok()) return Report(memory_ok, status);
  kestrel_session* object = ::new (buffer) kestrel_session();
  const kestrel::Status initialised =
      object->session.Init(model->model, SessionOptionsOf(options), static_cast<uint8_t*>(buffer) + kSessionObjectBytes,
                           buffer_size - kSessionObjectBytes);
  if (initialised.ok()) *session = object;
  return Report(initialised, status);
}

kestrel_status_code kestrel_session_push(kestrel_session* session, const kestrel_frame* frame, int64_t timestamp_us,
                                         kestrel_pose* pose, kestrel_status* status) {
  if (session == nullptr || frame == nullptr || pose == nullptr) {
    return Report(
        kestrel::Status::Error(kestrel::StatusCode::kInvalidArgument, "session_push: session, frame or pose is null"),
        status);
  }
  kestrel::Frame cpp_frame;
  cpp_frame.pixels = frame->pixels;
  cpp_frame.size_bytes = frame->size_bytes;
  cpp_frame.width = frame->width;
  cpp_frame.height = frame->height;
  cpp_frame.stride_bytes = frame->stride_bytes;
  cpp_frame.format = PixelFormatOf(frame->format);
  for (int i = 0; i < 2; ++i) {
    cpp_frame.chroma[i] =
        kestrel::Plane{frame->chroma[i].data, frame->chroma[i].size_bytes, frame->chroma[i].stride_bytes};
  }
  cpp_frame.encoding = YuvEncodingOf(frame->yuv_encoding);
  kestrel::Pose cpp_pose;
  const kestrel::Status pushed = session->session.Push(cpp_frame, timestamp_us, &cpp_pose);
  if (pushed.ok()) {
    for (int i = 0; i < 3; ++i) pose->position[i] = cpp_pose.position[i];
    for (int i = 0; i < 4; ++i) pose->orientation[i] = cpp_pose.orientation[i];
    for (int i = 0; i < 7; ++i) pose->raw[i] = cpp_pose.raw[i];
    pose->timestamp_us = cpp_pose.timestamp_us;
    pose->reset_counter = cpp_pose.reset_counter;
    pose->covariance_known = cpp_pose.covariance_known ? 1 : 0;
    for (int i = 0; i < 3; ++i) {
      pose->position_variance[i] = cpp_pose.position_variance[i];
      pose->orientation_variance[i] = cpp_pose.orientation_variance[i];
    }
  }
  return Report(pushed, status);
}

void kestrel_session_reset(kestrel_session* session) { session->session.Reset(); }

}  // extern "C"
