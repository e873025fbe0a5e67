// The size of a network before it is built: parameters, the largest weight and activation
// tensors and what one frame keeps for the backward pass, counted from the stage description
// (googlenet_spec.h) alone. `kestrel train` and `kestrel testmodel` refuse a configuration
// whose sizes are past their bounds up front, with the numbers, instead of allocating for tens
// of seconds and ending in std::bad_alloc. Counts are doubles: a hostile width or unit count
// overflows no integer here.
#ifndef KESTREL_TRAINER_MODEL_NETWORK_SIZE_H_
#define KESTREL_TRAINER_MODEL_NETWORK_SIZE_H_

#include <string>
#include <vector>

#include "trainer/model/googlenet_spec.h"

namespace kestrel::model {

// Widths beyond this would overflow the int channel counts of GoogLeNetStages; the parameter
// bound refuses every width above about 6.7 anyway.
inline constexpr double kMaxWidthMultiplier = 1000;

// At most this many parameters: 2^28, a 1 GiB float network, 4 GiB while training (weights,
// gradients and Adam's two moments), 256 MiB of int8 weights in a model file. GoogLeNet at width
// 1 with the FC head has 7.7 million (5,599,904 in the backbone).
inline constexpr double kMaxParameters = double(1 << 28);

struct NetworkSize {
  double parameters = 0;
  double largest_weight = 0;  // elements of the largest weight tensor
  std::string largest_weight_name;
  double largest_activation = 0;  // elements of the largest tensor one frame makes
  std::string largest_activation_name;
  // Float values one frame keeps for the backward pass (each conv-BN-ReLU's three outputs, each
  // max pool's output and indices), approximately; the input not included.
  double training_values = 0;
  std::string problem;  // a stage with no output at this input size ("conv1: no output at 3 x 3")
};

// The backbone `stages` on an input of `channels` x `height` x `width` (conv1's input channels
// are `channels`), ending in the global average pool.
NetworkSize EstimateBackbone(const std::vector<StageSpec>& stages, int channels, int height, int width);

// Adds a head on `features` pooled features: FC `fc_features` -> ReLU -> (3, 4) ...
void AddFcHead(double features, double fc_features, NetworkSize* size);
// ... or two LSTM cells of `hidden` units -> (3, 4) on each.
void AddLstmHead(double features, double hidden, NetworkSize* size);

// Bytes as "1.5 GiB", "640 MiB", "12 KiB".
std::string ByteText(double bytes);
// A number as "8143232" or "0.25" below ten million, "6.11e+10" from there.
std::string CountText(double count);

}  // namespace kestrel::model

#endif  // KESTREL_TRAINER_MODEL_NETWORK_SIZE_H_
