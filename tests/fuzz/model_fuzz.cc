// Fuzz target: a selector byte, then model bytes -> Model::Load (the verifier) ->
// Session::Measure / Init (the planner) -> inference on whatever loads (docs/reliability.md).
//
// The selector byte (the input's first) says how much of a model that loads to run, so that
// most executions stay cheap and the fuzzer keeps a costly input only where it adds coverage:
//   bits 0-1: PushInput frames, 1 + bits (a window of 3 fills at 3 and slides at 4);
//   bit 2: Reset, then the first frame again;   bit 3: one camera frame through Push;
//   bit 4: carried LSTM state (else the sliding window);   bit 5: the same again on the
//   optimised kernels, compared with the reference kernels;   bit 6: a window of 2 frames
//   (else the model's sequence_length).
// A model that loads is always verified with each CRC check, planned and initialised.
//
// Besides the sanitizers, it checks what the runtime promises about a model that loads:
//  - the CRC checks (loaded with each, both and neither) change only the verdict, to exactly the
//    code the file CRC, the weights' CRC and the packed copies give (CheckCrcVerdicts), and
//    Reverify agrees with Load;
//  - Measure's arena is exactly enough: Init succeeds with it and fails with one byte less;
//  - every pose is a unit quaternion with w >= 0, and Reset restores the state bit for bit;
//  - the optimised kernel table this CPU runs gives the reference table's bits (where packed
//    weight copies, which only the weights' check compares, match their weights).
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

// The selector byte's bits.
struct Selection {
  int frames = 1;
  bool reset = false;
  bool camera = false;
  HeadMode head_mode = HeadMode::kSlidingWindow;
  bool optimised = false;
  int32_t window_length = 0;
  explicit Selection(uint8_t bits)
      : frames(1 + (bits & 3)),
        reset((bits & 4) != 0),
        camera((bits & 8) != 0),
        head_mode((bits & 16) != 0 ? HeadMode::kCarriedState : HeadMode::kSlidingWindow),
        optimised((bits & 32) != 0),
        window_length((bits & 64) != 0 ? 2 : 0) {}
};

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

// One session over `model` with `options`: the selected frames, Reset and camera frame.
// Returns false when the model is too costly to run here.
bool RunSession(const Model& model, const SessionOptions& options, const Selection& selection, Outputs* out) {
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
  for (int f = 0; f < selection.frames; ++f) {
    Pose pose;
    const std::vector<int8_t> input = InputFor(input_bytes, f);
    const Status pushed = session.PushInput(input.data(), input.size(), &pose);
    FUZZ_CHECK(pushed.ok(), "PushInput: %s", pushed.message());
    CheckPose(pose);
    out->poses.push_back(pose);
  }
  if (selection.reset) {
    // Reset, then the first input again: the same bits as the first frame.
    session.Reset();
    Pose pose;
    const std::vector<int8_t> input = InputFor(input_bytes, 0);
    FUZZ_CHECK(session.PushInput(input.data(), input.size(), &pose).ok(), "PushInput after Reset");
    FUZZ_CHECK(std::memcmp(pose.raw, out->poses[0].raw, sizeof(pose.raw)) == 0, "Reset did not restore the state");
  }
  if (selection.camera) {
    const CameraFrame camera(1);
    Pose pose;
    const Status pushed = session.Push(camera.frame, &pose);
    FUZZ_CHECK(pushed.ok(), "Push of a %dx%d frame: %s", camera.frame.width, camera.frame.height, pushed.message());
    CheckPose(pose);
    out->poses.push_back(pose);
  }
  return true;
}

// Whether a weight tensor carries a packed copy, which the optimised kernels read instead of its
// weights. Only the weights' CRC check compares the copies with the weights (packed_weights.h).
bool HasPackedCopies(const Model& model) {
  for (int32_t i = 0; i < model.tensor_count(); ++i) {
    if (model.tensor(i).packed_buffer() != 0) return true;
  }
  return false;
}

// What each CRC check must say about a model that loads without them (model_verifier.cc): the
// file CRC first (kCorruptWeights when the weights changed too, else kCorruptModel; a format-3
// file must have one), then the weights' CRC, then (with the weights' check only) the packed
// copies' bytes against their weights (kInvalidModel); nothing else changes. Reverify agrees
// with Load. Returns whether the packed copies, if any, match the weights (so the optimised
// kernels must give the reference kernels' bits).
bool CheckCrcVerdicts(const Model& model, const uint8_t* data, size_t size, const Status& with_crcs) {
  const bool weights_match = model.ComputeWeightsCrc() == model.fb().weights_crc32();
  uint32_t file_crc = 0;
  const bool has_file_crc = model.ComputeFileCrc(&file_crc);
  StatusCode file_verdict = StatusCode::kOk;
  if (!has_file_crc) {
    if (model.fb().format_version() >= Model::kFileCrcFormatVersion) file_verdict = StatusCode::kCorruptModel;
  } else if (file_crc != *model.fb().file_crc32()) {
    file_verdict = weights_match ? StatusCode::kCorruptModel : StatusCode::kCorruptWeights;
  }
  Status with_one[2];  // [0]: only the weights' check, [1]: only the file's
  for (int file_check = 0; file_check < 2; ++file_check) {
    LoadOptions one;
    one.check_file_crc = file_check == 1;
    one.check_weights_crc = file_check == 0;
    Model again;
    with_one[file_check] = again.Load(data, size, one);
  }
  FUZZ_CHECK(with_one[1].code() == file_verdict, "with only the file CRC check Load says %s (%s), expected %s",
             StatusCodeName(with_one[1].code()), with_one[1].message(), StatusCodeName(file_verdict));
  const bool packed_differ = weights_match && with_one[0].code() == StatusCode::kInvalidModel && HasPackedCopies(model);
  const StatusCode weights_verdict = weights_match ? StatusCode::kOk : StatusCode::kCorruptWeights;
  FUZZ_CHECK(with_one[0].code() == weights_verdict || packed_differ,
             "with only the weights CRC check Load says %s (%s), expected %s", StatusCodeName(with_one[0].code()),
             with_one[0].message(), StatusCodeName(weights_verdict));
  const StatusCode both = file_verdict != StatusCode::kOk ? file_verdict : with_one[0].code();
  FUZZ_CHECK(with_crcs.code() == both, "with both CRC checks Load says %s (%s), expected %s",
             StatusCodeName(with_crcs.code()), with_crcs.message(), StatusCodeName(both));
  const Status reverified = model.Reverify();
  FUZZ_CHECK(reverified.code() == with_crcs.code(), "Reverify says %s, Load said %s", StatusCodeName(reverified.code()),
             StatusCodeName(with_crcs.code()));
  return with_one[0].ok() || !HasPackedCopies(model);
}

void FuzzModel(const uint8_t* input, size_t input_size) {
  if (input_size == 0) return;
  const Selection selection(input[0]);
  const uint8_t* data = input + 1;
  const size_t size = input_size - 1;
  const AlignedBuffer bytes(size, Model::kBufferAlignment);
  if (size > 0) std::memcpy(bytes.data(), data, size);

  // Without the CRC checks, so mutated files (which almost never keep their file CRC) and
  // mutated weights still reach the semantic checks, the planner and the kernels.
  Model model;
  LoadOptions unchecked;
  unchecked.check_weights_crc = false;
  unchecked.check_file_crc = false;
  const Status loaded = model.Load(bytes.data(), size, unchecked);
  Model checked;
  const Status with_crcs = checked.Load(bytes.data(), size);
  if (!loaded.ok()) {
    FUZZ_CHECK(!with_crcs.ok(), "loads with the CRC checks but not without them");
    return;
  }
  const bool packed_copies_match = CheckCrcVerdicts(model, bytes.data(), size, with_crcs);

  const InputTransform transform = ModelInputTransform(model);
  (void)transform;

  SessionOptions options;
  options.head_mode = selection.head_mode;
  options.window_length = selection.window_length;
  options.kernels = kernels::KernelChoice::kReference;
  Outputs reference;
  if (!RunSession(model, options, selection, &reference) || !selection.optimised) return;
  const kernels::KernelTable* optimised = nullptr;
  if (!kernels::SelectKernels(kernels::KernelChoice::kAuto, &optimised).ok() ||
      optimised == &kernels::ReferenceKernels()) {
    return;
  }
  options.kernels = kernels::KernelChoice::kAuto;
  Outputs fast;
  FUZZ_CHECK(RunSession(model, options, selection, &fast), "the optimised session did not run");
  if (!packed_copies_match) return;
  for (size_t i = 0; i < reference.poses.size(); ++i) {
    FUZZ_CHECK(std::memcmp(reference.poses[i].raw, fast.poses[i].raw, sizeof(Pose::raw)) == 0,
               "frame %zu: the optimised kernels differ from the reference kernels", i);
  }
}

}  // namespace
}  // namespace kestrel::fuzz

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  kestrel::fuzz::FuzzModel(data, size);
  return 0;
}
