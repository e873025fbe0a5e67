// Host-side writer of Kestrel model files (schema/kestrel_model.fbs, docs/model-format.md).
//
// The exporter, the test-model generator and the tests build models through this one API: add
// tensors with their quantization, add operators to a stage (the builder derives every
// requantization multiplier from the tensors' float scales), set the input spec and the roles,
// then Finish() serialises, sets the weights' CRC and runs the runtime's own verifier on the
// result, so a builder never hands out a file the runtime would reject.
//
// Host code: it allocates freely and throws std::invalid_argument on misuse and
// std::runtime_error when the finished model fails verification.
#ifndef KESTREL_TRAINER_MODEL_FILE_MODEL_BUILDER_H_
#define KESTREL_TRAINER_MODEL_FILE_MODEL_BUILDER_H_

#include <cstdint>
#include <string>
#include <vector>

#include "kestrel/model.h"
#include "kestrel/schema/kestrel_model_generated.h"

namespace kestrel::model_file {

// A real multiplier m > 0 as m = multiplier * 2^(shift - 31) with multiplier in [2^30, 2^31)
// (frexp: m = f * 2^e with f in [0.5, 1), multiplier = round(f * 2^31), shift = e; a rounding
// up to 2^31 becomes 2^30 with shift + 1). Throws std::invalid_argument when m is not positive
// and finite or the shift leaves the runtime's range [-31, 31].
struct QuantizedMultiplier {
  int32_t multiplier;
  int32_t shift;
};
QuantizedMultiplier QuantizeMultiplier(double real_multiplier);

// Geometry of a convolution or pool window.
struct WindowGeometry {
  int32_t stride_h = 1;
  int32_t stride_w = 1;
  int32_t pad_top = 0;
  int32_t pad_bottom = 0;
  int32_t pad_left = 0;
  int32_t pad_right = 0;
  static WindowGeometry Square(int32_t stride, int32_t pad) { return {stride, stride, pad, pad, pad, pad}; }
};

// The stored CRC-32 of a model's buffers (what Model.weights_crc32 must hold).
uint32_t WeightsCrc(const fb::ModelT& model);
// Packs `model` with the file identifier, buffers 64-byte aligned; no checks and no update of the
// weights' CRC (tests use it to write deliberately broken files). When `model.file_crc32` has a
// value (any: it is a placeholder), the packed file is sealed: the field gets the file's CRC
// (kestrel::FileCrc32), so a change made to the table before packing is not mistaken for damage.
std::vector<uint8_t> Serialize(const fb::ModelT& model);

struct ModelBuilderOptions {
  // Store a BLOCKED_16X4 copy (kestrel/packed_weights.h) of the weights of every conv, fully
  // connected and LSTM operator, which the optimised kernel tables need. Without the copies the
  // file is smaller by about the weights' size (flash on embedded targets, where the reference
  // kernels run anyway), and every table runs the reference kernel for those operators.
  bool packed_weights = true;
};

class ModelBuilder {
 public:
  explicit ModelBuilder(const ModelBuilderOptions& options = ModelBuilderOptions());

  // --- tensors (each returns the tensor's index) -------------------------------------------
  // An activation computed at run time, per-tensor quantization (int32: zero point 0).
  int AddActivation(const std::string& name, fb::ElementType type, const std::vector<int32_t>& shape, float scale,
                    int32_t zero_point);
  // The pose result: int32 [1, 7], no quantization (the PoseOutput operator fixes its formats).
  int AddPoseTensor(const std::string& name);
  // Recurrent state, kept across frames and zeroed by reset.
  int AddState(const std::string& name, fb::ElementType type, const std::vector<int32_t>& shape, float scale,
               int32_t zero_point);
  // Symmetric int8 weights, values in [-127, 127]; one scale per row (axis 0) or one for all.
  int AddWeights(const std::string& name, const std::vector<int32_t>& shape, const std::vector<int8_t>& values,
                 const std::vector<float>& scales);
  // int32 bias of the layer reading `input` with `weights`: scale input_scale * weight_scale[c].
  int AddBias(const std::string& name, const std::vector<int32_t>& values, int input, int weights);

  const fb::TensorT& tensor(int index) const;
  int tensor_count() const;
  float scale(int index) const { return tensor(index).quantization->scale.at(0); }
  int32_t zero_point(int index) const { return tensor(index).quantization->zero_point.at(0); }

  // --- operators, appended to `stage` in execution order ----------------------------------
  void AddConv2D(Stage stage, const std::string& name, int input, int filter, int bias, int output,
                 const WindowGeometry& geometry, bool relu);
  void AddPool2D(Stage stage, const std::string& name, fb::PoolKind kind, int input, int output, int32_t filter_h,
                 int32_t filter_w, const WindowGeometry& geometry, bool ceil_mode);
  void AddConcat(Stage stage, const std::string& name, const std::vector<int>& inputs, int output);
  void AddFullyConnected(Stage stage, const std::string& name, int input, int weights, int bias, int output, bool relu);
  void AddLstmCell(Stage stage, const std::string& name, int x, int input_weights, int recurrent_weights, int bias,
                   int h_state, int c_state, int h_out, int32_t cell_integer_bits);
  void AddPoseOutput(Stage stage, const std::string& name, int position, int orientation, int output);

  // The requantization AddConv2D / AddFullyConnected store for `output` (one pair per weight scale).
  std::vector<QuantizedMultiplier> LayerRequantization(int input, int weights, int output) const;

  // --- the model as a whole -----------------------------------------------------------------
  void SetInput(const fb::InputSpecT& spec, int tensor);
  void SetFeatureTensor(int tensor);
  void SetOutputTensor(int tensor);
  void SetSequenceLength(int32_t frames);
  void AddMetadata(const std::string& key, const std::string& value);
  // The held-out error variances every pose carries (schema PoseCovariance); `variances.known`
  // false removes them.
  void SetPoseCovariance(const PoseVariances& variances);

  // Serialises (CRC set, buffers aligned) and verifies with Model::Load; throws
  // std::runtime_error with the verifier's message if the runtime would reject the file.
  std::vector<uint8_t> Finish();

  fb::ModelT& model() { return model_; }

 private:
  int AddTensor(const std::string& name, fb::ElementType type, const std::vector<int32_t>& shape);
  void CheckTensorIndex(int index) const;
  fb::OperatorT& AddOperator(Stage stage, const std::string& name, std::vector<int32_t> inputs, int output);
  // Attaches the packed copy of weight tensor `weights` (once, however many operators read it)
  // when the options ask for packed weights.
  void PackWeights(int weights);

  ModelBuilderOptions options_;
  fb::ModelT model_;
};

}  // namespace kestrel::model_file

#endif  // KESTREL_TRAINER_MODEL_FILE_MODEL_BUILDER_H_
