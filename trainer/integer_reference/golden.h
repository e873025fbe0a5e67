// Golden vectors (schema/kestrel_golden.fbs): for a few frames, the input tensor and every
// tensor the integer reference computed, stored beside a model. Any build of the runtime, on
// any ISA, replays them and must match every value (docs/model-format.md, "Golden vectors").
//
// Host code, no libtorch: the aarch64 test build links it too.
#ifndef KESTREL_TRAINER_INTEGER_REFERENCE_GOLDEN_H_
#define KESTREL_TRAINER_INTEGER_REFERENCE_GOLDEN_H_

#include <array>
#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "kestrel/kernels/select.h"
#include "kestrel/preprocess.h"
#include "kestrel/worker_pool.h"
#include "trainer/integer_reference/integer_reference.h"

namespace kestrel::integer_reference {

// A camera frame, 8-bit BGR, rows packed (what imread's IMREAD_COLOR gives, without padding).
struct GoldenCamera {
  int32_t width = 0;
  int32_t height = 0;
  std::vector<uint8_t> bgr;
  bool empty() const { return bgr.empty(); }
  Frame AsFrame() const;  // a view of `bgr` for Preprocess and Session::Push
};

struct GoldenFrame {
  std::vector<int8_t> input;                    // the int8 input tensor, NHWC
  GoldenCamera camera;                          // empty, or the frame `input` is the preprocessing of
  std::map<int, std::vector<int64_t>> tensors;  // tensor index -> values after the frame
  std::array<int32_t, 7> pose{};
  std::string source;
};

struct GoldenSet {
  uint32_t model_weights_crc32 = 0;
  HeadMode mode = HeadMode::kSlidingWindow;
  int window = 1;
  std::vector<GoldenFrame> frames;  // pushed in order after a reset
};

// Runs the integer reference over `inputs` (in order, from a reset) and records every
// activation and state tensor of every frame (a concat's inputs only through its output, of
// which they are channel slices). cameras[f], where given and not empty, is stored with frame f:
// the caller's own preprocessing of it must be inputs[f] (the trainer's, for an export).
GoldenSet MakeGolden(const std::vector<uint8_t>& model_bytes, HeadMode mode, int window,
                     const std::vector<std::vector<int8_t>>& inputs, const std::vector<std::string>& sources,
                     const std::vector<GoldenCamera>& cameras = {});

// `frames` int8 input tensors for the model's input, the same on every platform: each element is
// the top 8 bits of one draw of std::mt19937(seed), whose output sequence the C++ standard fixes.
// For golden vectors that need no data (the committed fixture, `kestrel golden`).
std::vector<std::vector<int8_t>> DeterministicInputs(const std::vector<uint8_t>& model_bytes, int frames,
                                                     uint32_t seed);
// A camera frame of (3 width + 1) x (2 height + 3) pixels for the model's input of width x height,
// each byte the top 8 bits of one draw of std::mt19937(seed): a reduction by about 3, not a
// whole number, so that both resampling rules do real work.
GoldenCamera DeterministicCamera(const std::vector<uint8_t>& model_bytes, uint32_t seed);
// MakeGolden on DeterministicInputs(model_bytes, frames, seed), except frame 0, which is
// DeterministicCamera(model_bytes, seed) preprocessed through the model's InputSpec and stored
// with its camera frame; frame f's source reads "mt19937 seed S frame f".
GoldenSet MakeDeterministicGolden(const std::vector<uint8_t>& model_bytes, HeadMode mode, int window, int frames,
                                  uint32_t seed);

std::vector<uint8_t> SerializeGolden(const GoldenSet& golden, const std::vector<uint8_t>& model_bytes);
// Decodes a golden file against the model it belongs to (the weights' CRC must match). Throws
// std::runtime_error when the bytes are not a golden file of this model.
GoldenSet ParseGolden(const std::vector<uint8_t>& bytes, const std::vector<uint8_t>& model_bytes);

// What replaying a golden set on the runtime found.
struct GoldenReplay {
  std::string kernels;  // the kernel table that ran
  int frames = 0;
  int64_t compared_values = 0;
  int64_t mismatched_values = 0;
  int64_t max_abs_diff = 0;
  std::string first_mismatch;  // "frame 3, tensor 'inception4a.branch2.1' element 17: 12 != 13"
};

// Pushes every golden frame through a runtime Session on `model_bytes` with `kernels` and
// `workers` (as in SessionOptions): its camera frame where it has one (the model's InputSpec
// preprocesses it, and the input tensor is compared too), its input tensor otherwise; compares
// every recorded tensor and the pose. Throws
// std::runtime_error when the model does not load, does not belong to the golden set, or the
// kernel table is not available here.
GoldenReplay ReplayGolden(const std::vector<uint8_t>& model_bytes, const GoldenSet& golden,
                          kernels::KernelChoice kernels = kernels::KernelChoice::kAuto, WorkerPool* workers = nullptr);

}  // namespace kestrel::integer_reference

#endif  // KESTREL_TRAINER_INTEGER_REFERENCE_GOLDEN_H_
