// A Kestrel model: a verified, zero-copy view over model bytes the caller owns.
//
// Loading is verification (docs/model-format.md, "What the verifier checks"): FlatBuffers'
// Verifier for the structure, the CRC-32 of the whole file (format 3 on) and of the weights, then
// the runtime's semantic checks for everything a kernel or the planner relies on. Any byte string gives either a model
// every other part of the runtime can use without further checks, or an error Status that names the operator, tensor
// and field at fault. Nothing is copied and nothing is allocated: the bytes must stay alive and unchanged while the
// Model (and any Session on it) is in use.
#ifndef KESTREL_MODEL_H_
#define KESTREL_MODEL_H_

#include <cstddef>
#include <cstdint>

#include "kestrel/preprocess.h"
#include "kestrel/status.h"

namespace kestrel {

// The tables of schema/kestrel_model.fbs, declared only: this header (like every installed one)
// does not include flatc's generated header, which pins one FlatBuffers version, so a host with
// another FlatBuffers (or none) can include it. Code that reads the tables (the runtime's sources,
// the trainer, the tools) includes "kestrel/schema/kestrel_model_generated.h" itself.
namespace fb {
struct Model;
struct Tensor;
struct Operator;
enum class ElementType : int8_t;
enum class OperatorOptions : uint8_t;
}  // namespace fb

// The three operator lists of a model, in the order a frame runs them.
enum class Stage : uint8_t { kBackbone = 0, kRecurrent = 1, kReadout = 2 };
constexpr int kStageCount = 3;
const char* StageName(Stage stage);  // "backbone", "head_recurrent", "head_readout"

const char* OperatorTypeName(fb::OperatorOptions type);  // "Conv2D", "Pool2D", ...

// Bytes of one element of `type` (1, 2 or 4); 0 for a value outside the enum.
size_t ElementBytes(fb::ElementType type);

// The model's PoseCovariance (docs/model-format.md): the variances of the pose errors the
// exporter measured on held-out frames. known = false for a file without one (older exports).
struct PoseVariances {
  bool known = false;
  float position[3] = {0, 0, 0};     // m^2 along the world frame's x, y, z
  float orientation[3] = {0, 0, 0};  // rad^2 of the error rotation about the camera's x, y, z
  int32_t held_out_frames = 0;
};

// Tools that report the CRC status themselves (kestrel inspect) and fuzzers that need mutated
// files to reach the semantic checks turn these off; a runtime that is going to execute the
// model never should.
struct LoadOptions {
  bool check_weights_crc = true;
  // Model.file_crc32 over every byte, and, from format 3, that the field is there at all.
  bool check_file_crc = true;
};

// What the CRCs of a loaded model cover: every byte (format 3 and later), or only the weight
// values (older files, which have no file CRC; docs/reliability.md says what that leaves open).
enum class IntegrityCoverage : uint8_t { kWholeFile, kWeightsOnly };
const char* IntegrityCoverageName(IntegrityCoverage coverage);  // "whole file", "weights only"

// The CRC-32 of `size` bytes at `data` with the four at `field_offset` (where file_crc32 is
// stored) read as zero: what Model.file_crc32 must hold. The model writer seals files with it.
uint32_t FileCrc32(const uint8_t* data, size_t size, size_t field_offset);

class Model {
 public:
  // The newest format this runtime reads; it reads every one from kOldestFormatVersion. Format 2
  // adds InputSpec.resample = AREA_WHEN_REDUCING, which a format-1 runtime would ignore (and
  // resize bilinearly). Format 3 requires Model.file_crc32: a format-3 file without it is
  // damaged, which is what lets one flipped bit never pass for an older, weights-only file.
  static constexpr uint32_t kFormatVersion = 3;
  static constexpr uint32_t kOldestFormatVersion = 1;
  static constexpr uint32_t kAreaResampleFormatVersion = 2;  // the first with AREA_WHEN_REDUCING
  static constexpr uint32_t kFileCrcFormatVersion = 3;       // the first that requires file_crc32
  // Bounds that keep verification and planning cheap and every count inside int32.
  static constexpr int32_t kMaxTensors = 4096;
  static constexpr int32_t kMaxOperators = 4096;  // the three lists together
  static constexpr int32_t kMaxSequenceLength = 1024;
  static constexpr int32_t kMaxRank = 4;
  static constexpr int64_t kMaxTensorElements = int64_t{1} << 28;
  // The caller's pointer must be this aligned; buffers sit at multiples of kBufferAlignment from
  // the start of the file, so weights are at least kDataAlignment-aligned in memory.
  static constexpr size_t kDataAlignment = 16;
  static constexpr size_t kBufferAlignment = 64;

  // Verifies `size` bytes at `data` and, on success, makes this Model a view of them. On failure
  // the Model is left unloaded.
  Status Load(const uint8_t* data, size_t size, const LoadOptions& options = LoadOptions());

  bool loaded() const { return model_ != nullptr; }
  const uint8_t* data() const { return data_; }
  size_t size() const { return size_; }

  // The verified FlatBuffer. Everything below is a shorthand over it.
  const fb::Model& fb() const { return *model_; }

  int32_t tensor_count() const;
  const fb::Tensor& tensor(int32_t index) const;
  // Constant data of a tensor that has a buffer, nullptr for an activation or state tensor.
  const uint8_t* constant_data(int32_t index) const;

  int32_t operator_count(Stage stage) const;
  const fb::Operator& op(Stage stage, int32_t index) const;

  int32_t input_tensor() const;
  int32_t feature_tensor() const;
  int32_t output_tensor() const;
  bool has_recurrent_head() const { return operator_count(Stage::kRecurrent) > 0; }

  PoseVariances pose_variances() const;

  // The CRC-32 of every buffer's data in buffer order (what weights_crc32 must hold).
  uint32_t ComputeWeightsCrc() const;
  // FileCrc32 of the viewed bytes (what file_crc32 must hold); false when the file has no
  // file_crc32 field.
  bool ComputeFileCrc(uint32_t* crc) const;
  IntegrityCoverage integrity_coverage() const;

  // Runs Load's verification again over the bytes this model views, with the CRC checks on:
  // kCorruptWeights when a weight bit changed since Load, kCorruptModel when another byte of a
  // format-3 file did, kInvalidModel when the structure or another checked field of an older one
  // did (the structure is verified before the CRC walks it, so damage
  // anywhere cannot send the check out of bounds). A periodic check between frames catches
  // memory faults in weights that are read in place; it costs about as much as Load.
  Status Reverify() const;

 private:
  const uint8_t* data_ = nullptr;
  size_t size_ = 0;
  const fb::Model* model_ = nullptr;
};

// How a camera frame becomes this model's input tensor (its InputSpec, for kestrel::Preprocess).
InputTransform ModelInputTransform(const Model& model);

// Shape helpers for verified tensors: element count, and bytes of the whole tensor.
int64_t ElementCount(const fb::Tensor& tensor);
size_t TensorBytes(const fb::Tensor& tensor);

}  // namespace kestrel

#endif  // KESTREL_MODEL_H_
