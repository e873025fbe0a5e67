// Test models: valid Kestrel models with random int8 weights but realistic activations, for
// tests, benchmarks and `kestrel testmodel`.
//
// Realistic means every layer uses the int8 range: the generator pushes one random camera frame
// through the network as it builds it. For each layer it computes the real-valued outputs
// (accumulator * input scale * weight scale) on the actual int8 input coming from the previous,
// already quantized layer, at up to kStatSamples random output positions, takes their range
// (ReLU: [0, max]) as the output quantization, then runs the runtime's reference kernel to get
// the int8 input of the next layer. All four branches of an inception block share one output
// quantization (the range over all of them), as the concat requires. Weights are uniform
// integers in [-127, 127] with per-channel scales for He-initialised real weights (std
// sqrt(2 / fan_in), each channel scaled by a random factor in [0.75, 1.25]); BatchNorm is folded
// by construction (conv + bias).
//
// Architectures (backbone, then a global average pool to the feature vector):
//   googlenet: trainer/model/googlenet_spec.h, torchvision's Inception v1 without aux heads.
//   tiny:      TinyStages(): conv 3x3/2 (16) - max pool 3/2 - conv 1x1 (32) - inception (56) -
//              max pool 2/2 - inception (80), channels scaled by the width; every operator kind
//              of the backbone in a few kilobytes (the hostile-input tests use it).
// Heads (the paper's):
//   fc:   FC fc_units + ReLU, then FC 3 (position) and FC 4 (orientation) with int32 outputs.
//   lstm: two LSTM cells of lstm_units (position, orientation) on the feature, then FC 3 / FC 4.
// Both end in PoseOutput. Position outputs carry scale 2^-20 m.
#ifndef KESTREL_TRAINER_MODEL_FILE_RANDOM_MODEL_H_
#define KESTREL_TRAINER_MODEL_FILE_RANDOM_MODEL_H_

#include <cstdint>
#include <string>
#include <vector>

#include "kestrel/preprocess.h"
#include "trainer/model/googlenet_spec.h"

namespace kestrel::model_file {

enum class RandomModelArch { kGoogLeNet, kTiny };
enum class RandomModelHead { kFullyConnected, kLstm };

struct RandomModelOptions {
  RandomModelArch arch = RandomModelArch::kGoogLeNet;
  RandomModelHead head = RandomModelHead::kLstm;
  int input_size = 224;
  double width = 1.0;
  uint32_t seed = 1;
  int sequence_length = 0;  // 0: 1 for the FC head, kDefaultLstmSequenceLength for the LSTM head
  int fc_units = 2048;
  int lstm_units = 64;
  bool progress = true;        // a progress line on stderr (trainer/util/progress.h)
  bool packed_weights = true;  // ModelBuilderOptions::packed_weights
  // The input spec's rule; bilinear unless asked, so that test models and the committed
  // fixtures made from them compute as they did.
  ResampleFilter resample = ResampleFilter::kBilinear;
};

constexpr int kDefaultLstmSequenceLength = 5;
constexpr int kStatSamples = 8192;

// The tiny backbone as GoogLeNet-style stages.
std::vector<model::StageSpec> TinyStages(double width_multiplier);

// Builds and serialises the model (verified by the runtime before it is returned). Throws
// std::invalid_argument for unusable options.
std::vector<uint8_t> GenerateRandomModel(const RandomModelOptions& options);

// Parsers for the command line ("googlenet" | "tiny", "fc" | "lstm").
RandomModelArch ParseRandomModelArch(const std::string& name);
RandomModelHead ParseRandomModelHead(const std::string& name);

}  // namespace kestrel::model_file

#endif  // KESTREL_TRAINER_MODEL_FILE_RANDOM_MODEL_H_
