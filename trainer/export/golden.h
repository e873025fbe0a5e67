// Golden vectors (schema/kestrel_golden.fbs): for a few frames, the input tensor and every
// tensor the integer reference computed, stored beside a model. Any build of the runtime, on
// any ISA, replays them and must match every value (docs/model-format.md, "Golden vectors").
//
// Host code, no libtorch: the aarch64 test build links it too.
#ifndef KESTREL_TRAINER_EXPORT_GOLDEN_H_
#define KESTREL_TRAINER_EXPORT_GOLDEN_H_

#include <array>
#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "kestrel/kernels/kernel_types.h"
#include "trainer/export/integer_reference.h"

namespace kestrel::exporter {

struct GoldenFrame {
  std::vector<int8_t> input;                    // the int8 input tensor, NHWC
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
// which they are channel slices).
GoldenSet MakeGolden(const std::vector<uint8_t>& model_bytes, HeadMode mode, int window,
                     const std::vector<std::vector<int8_t>>& inputs, const std::vector<std::string>& sources);

std::vector<uint8_t> SerializeGolden(const GoldenSet& golden, const std::vector<uint8_t>& model_bytes);
// Decodes a golden file against the model it belongs to (the weights' CRC must match). Throws
// std::runtime_error when the bytes are not a golden file of this model.
GoldenSet ParseGolden(const std::vector<uint8_t>& bytes, const std::vector<uint8_t>& model_bytes);

// What replaying a golden set on the runtime found.
struct GoldenReplay {
  int frames = 0;
  int64_t compared_values = 0;
  int64_t mismatched_values = 0;
  int64_t max_abs_diff = 0;
  std::string first_mismatch;  // "frame 3, tensor 'inception4a.branch2.1' element 17: 12 != 13"
};

// Pushes every golden frame's input through a runtime Session on `model_bytes` with `kernels`
// (nullptr: reference) and compares every recorded tensor and the pose. Throws
// std::runtime_error when the model does not load or does not belong to the golden set.
GoldenReplay ReplayGolden(const std::vector<uint8_t>& model_bytes, const GoldenSet& golden,
                          const kernels::KernelTable* kernels = nullptr);

}  // namespace kestrel::exporter

#endif  // KESTREL_TRAINER_EXPORT_GOLDEN_H_
