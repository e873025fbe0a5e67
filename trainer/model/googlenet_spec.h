// The GoogLeNet (Inception v1) backbone in torchvision's layout, as data: the libtorch model
// (trainer/model/) and the test-model generator both build from this one description, so the
// float network and the integer graphs cannot drift apart.
//
// torchvision's variant: every conv is conv-BN-ReLU, the "5x5" branch uses a 3x3 kernel, every
// max pool has ceil_mode, the pool branch is max pool 3x3/1 pad 1 then a 1x1 conv, and the
// backbone ends in a global average pool (1024 features at full width). At 224x224 and width 1
// it is 1.50 G multiply-adds.
#ifndef KESTREL_TRAINER_MODEL_GOOGLENET_SPEC_H_
#define KESTREL_TRAINER_MODEL_GOOGLENET_SPEC_H_

#include <string>
#include <vector>

namespace kestrel::model {

struct ConvSpec {
  std::string name;
  int in_channels;
  int out_channels;
  int kernel;
  int stride;
  int padding;  // same on all four sides
};

struct MaxPoolSpec {
  std::string name;
  int kernel;
  int stride;
  int padding;
  bool ceil_mode;
};

// Four branches concatenated along channels, in this order:
//   b1: 1x1 conv; b2: 1x1 reduce then 3x3; b3: 1x1 reduce then 3x3 (torchvision's "5x5");
//   b4: 3x3/1 max pool (pad 1, ceil) then 1x1 projection.
struct InceptionSpec {
  std::string name;
  int in_channels;
  int ch1x1;
  int ch3x3_reduce;
  int ch3x3;
  int ch5x5_reduce;
  int ch5x5;
  int pool_proj;
  int out_channels() const { return ch1x1 + ch3x3 + ch5x5 + pool_proj; }
};

enum class StageSpecKind { kConv, kMaxPool, kInception };

struct StageSpec {
  StageSpecKind kind;
  ConvSpec conv;            // kConv
  MaxPoolSpec pool;         // kMaxPool
  InceptionSpec inception;  // kInception
};

// Channel counts scaled by `width_multiplier`: round(c * m) to a multiple of 4, at least 4
// (width 1 gives torchvision's numbers exactly).
int ScaledChannels(int channels, double width_multiplier);

// The backbone from the image (3 channels) to the last inception block, in execution order;
// the global average pool that follows is implied. Names follow torchvision ("conv1",
// "maxpool1", "inception3a", ...). The PoseNet auxiliary heads attach after "inception4a" and
// "inception4d".
std::vector<StageSpec> GoogLeNetStages(double width_multiplier);

// Channels of the feature vector (the global average pool of the last stage).
int GoogLeNetFeatureChannels(double width_multiplier);

}  // namespace kestrel::model

#endif  // KESTREL_TRAINER_MODEL_GOOGLENET_SPEC_H_
