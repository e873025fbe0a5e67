// Fuzz target: model bytes -> Model::Load (the verifier) -> Session::Measure / Init (the planner)
// -> inference on whatever loads (docs/reliability.md).
//
// Besides the sanitizers, it checks what the runtime promises about a model that loads:
//  - the CRC changes only the verdict on the weights: with the check on, Load gives the same
//    result or kCorruptWeights, and Reverify agrees with Load;
//  - Measure's arena is exactly enough: Init succeeds with it and fails with one byte less;
//  - every pose is a unit quaternion with w >= 0, and the same input gives the same bits again;
//  - the optimised kernel table this CPU runs gives the reference table's bits.
// Models too costly for one fuzz iteration (kMaxMacs, kMaxArenaBytes) stop after the planner.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <new>
#include <vector>

#include "kestrel/kernels/reference.h"
#include "kestrel/kernels/select.h"
#include "kestrel/memory_planner.h"
#include "kestrel/model.h"
#include "kestrel/model_stats.h"
#include "kestrel/schema/kestrel_model_generated.h"
#include "kestrel/session.h"
#include "tests/fuzz/fuzz_check.h"

namespace kestrel::fuzz {
namespace {

constexpr int64_t kMaxMacs = 4'000'000;  // per frame, sliding window included
constexpr size_t kMaxArenaBytes = size_t{64} << 20;
constexpr int kFrames = 3;  // fills a window of 3, then slides it

// Exactly `size` bytes (so ASan sees any read past the end) at `alignment`.
struct AlignedBuffer {
  struct Delete {
    size_t alignment;
    void operator()(uint8_t* p) const { ::operator delete[](p, std::align_val_t(alignment)); }
  };
  std::unique_ptr<uint8_t[], Delete> bytes;
  AlignedBuffer(size_t size, size_t alignment)
      : bytes(static_cast<uint8_t*>(::operator new[](size == 0 ? 1 : size, std::align_val_t(alignment))),
              Delete{alignment}) {}
  uint8_t* data() const { return bytes.get(); }
};

void CheckPose(const Pose& pose) {
  double norm = 0;
  for (float q : pose.orientation) norm += double(q) * q;
  FUZZ_CHECK(std::fabs(norm - 1.0) < 1e-6, "quaternion norm^2 %.9f", norm);
  FUZZ_CHECK(pose.orientation[0] >= 0, "quaternion w %.9f < 0", double(pose.orientation[0]));
  for (float p : pose.position) FUZZ_CHECK(std::isfinite(p), "position not finite");
}

// A deterministic input tensor and camera frame, different for each frame number.
std::vector<int8_t> InputFor(size_t bytes, int frame) {
  std::vector<int8_t> input(bytes);
  for (size_t i = 0; i < bytes; ++i) input[i] = static_cast<int8_t>((i * 37 + size_t(frame) * 101 + 11) & 0xFF);
  return input;
}

struct CameraFrame {
  static constexpr int kWidth = 23, kHeight = 17, kStride = 23 * 3 + 5;
  std::vector<uint8_t> pixels;
  Frame frame;
  explicit CameraFrame(int seed) : pixels(size_t(kStride) * kHeight) {
    for (size_t i = 0; i < pixels.size(); ++i) pixels[i] = static_cast<uint8_t>((i * 13 + size_t(seed) * 7) & 0xFF);
    frame.pixels = pixels.data();
    frame.size_bytes = pixels.size();
    frame.width = kWidth;
    frame.height = kHeight;
    frame.stride_bytes = kStride;
    frame.format = PixelFormat::kRgb888;
  }
};

struct Outputs {
  std::vector<Pose> poses;
};

// One session over `model` with `options`: kFrames input tensors, a reset, one camera frame.
// Returns false when the model is too costly to run here.
bool RunSession(const Model& model, const SessionOptions& options, Outputs* out) {
  AlignedBuffer scratch(MemoryPlan::BookkeepingBytes(model), MemoryPlan::kAlignment);
  MemoryReport report;
  const Status measured =
      Session::Measure(model, options, scratch.data(), MemoryPlan::BookkeepingBytes(model), &report);
  if (!measured.ok() || report.arena_bytes > kMaxArenaBytes) return false;

  AlignedBuffer arena(report.arena_bytes, MemoryPlan::kAlignment);
  Session session;
  if (report.arena_bytes > 0) {
    const Status small = session.Init(model, options, arena.data(), report.arena_bytes - 1);
    FUZZ_CHECK(small.code() == StatusCode::kArenaTooSmall, "Init with %zu - 1 bytes: %s", report.arena_bytes,
               small.message());
  }
  const Status init = session.Init(model, options, arena.data(), report.arena_bytes);
  FUZZ_CHECK(init.ok(), "Init with the measured %zu bytes: %s", report.arena_bytes, init.message());

  const ModelStats stats = ComputeModelStats(model);
  const int32_t window = session.window_length() > 0 ? session.window_length() : 1;
  if (stats.macs + int64_t{window - 1} * stats.recurrent_macs > kMaxMacs) return false;

  const size_t input_bytes = TensorBytes(model.tensor(model.input_tensor()));
  for (int f = 0; f < kFrames; ++f) {
    Pose pose;
    const std::vector<int8_t> input = InputFor(input_bytes, f);
    const Status pushed = session.PushInput(input.data(), input.size(), &pose);
    FUZZ_CHECK(pushed.ok(), "PushInput: %s", pushed.message());
    CheckPose(pose);
    out->poses.push_back(pose);
  }
  // Reset, then the first input again: the same bits as the first frame.
  session.Reset();
  {
    Pose pose;
    const std::vector<int8_t> input = InputFor(input_bytes, 0);
    FUZZ_CHECK(session.PushInput(input.data(), input.size(), &pose).ok(), "PushInput after Reset");
    FUZZ_CHECK(std::memcmp(pose.raw, out->poses[0].raw, sizeof(pose.raw)) == 0, "Reset did not restore the state");
  }
  const CameraFrame camera(1);
  Pose pose;
  const Status pushed = session.Push(camera.frame, &pose);
  FUZZ_CHECK(pushed.ok(), "Push of a %dx%d frame: %s", camera.frame.width, camera.frame.height, pushed.message());
  CheckPose(pose);
  out->poses.push_back(pose);
  return true;
}

void FuzzModel(const uint8_t* data, size_t size) {
  const AlignedBuffer bytes(size, Model::kBufferAlignment);
  if (size > 0) std::memcpy(bytes.data(), data, size);

  // Without the CRC check, so mutated weights still reach the planner and the kernels.
  Model model;
  LoadOptions no_crc;
  no_crc.check_weights_crc = false;
  const Status loaded = model.Load(bytes.data(), size, no_crc);
  Model checked;
  const Status with_crc = checked.Load(bytes.data(), size);
  if (!loaded.ok()) {
    FUZZ_CHECK(!with_crc.ok(), "loads with the CRC check but not without it");
    return;
  }
  FUZZ_CHECK(with_crc.ok() || with_crc.code() == StatusCode::kCorruptWeights, "the CRC check changed the verdict: %s",
             with_crc.message());
  FUZZ_CHECK((model.ComputeWeightsCrc() == model.fb().weights_crc32()) == with_crc.ok(), "CRC verdicts differ");
  const Status reverified = model.Reverify();
  FUZZ_CHECK(reverified.code() == with_crc.code(), "Reverify says %s, Load said %s", StatusCodeName(reverified.code()),
             StatusCodeName(with_crc.code()));

  const InputTransform transform = ModelInputTransform(model);
  (void)transform;

  const kernels::KernelTable* optimised = nullptr;
  const bool have_optimised = kernels::SelectKernels(kernels::KernelChoice::kAuto, &optimised).ok() &&
                              optimised != &kernels::ReferenceKernels();
  for (HeadMode mode : {HeadMode::kSlidingWindow, HeadMode::kCarriedState}) {
    SessionOptions options;
    options.head_mode = mode;
    options.kernels = kernels::KernelChoice::kReference;
    Outputs reference;
    if (!RunSession(model, options, &reference)) continue;
    if (!have_optimised) continue;
    options.kernels = kernels::KernelChoice::kAuto;
    Outputs fast;
    FUZZ_CHECK(RunSession(model, options, &fast), "the optimised session did not run");
    for (size_t i = 0; i < reference.poses.size(); ++i) {
      FUZZ_CHECK(std::memcmp(reference.poses[i].raw, fast.poses[i].raw, sizeof(Pose::raw)) == 0,
                 "frame %zu: the optimised kernels differ from the reference kernels", i);
    }
    if (!model.has_recurrent_head()) break;  // the head mode changes nothing
  }
}

}  // namespace
}  // namespace kestrel::fuzz

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  kestrel::fuzz::FuzzModel(data, size);
  return 0;
}
