// What a model's operators are and cost: a description of each, multiply-adds, parameters and
// weight bytes, per operator and in total (runtime/src/ops/ defines them per operator kind).
#ifndef KESTREL_MODEL_STATS_H_
#define KESTREL_MODEL_STATS_H_

#include <cstdint>

#include "kestrel/model.h"

namespace kestrel {

struct OperatorStats {
  int64_t macs = 0;          // multiply-adds of one run (conv, fully connected and LSTM dot products)
  int64_t params = 0;        // elements of its constant inputs
  int64_t weight_bytes = 0;  // bytes of its constant inputs
};

OperatorStats ComputeOperatorStats(const Model& model, const fb::Operator& op);

// What tells `op` from other operators of its type: "3x3/2 pad 1 relu", "max 3x3/2 ceil",
// "4 inputs" (empty where nothing does).
struct OperatorDescription {
  char text[64];
};
OperatorDescription DescribeOperator(const Model& model, const fb::Operator& op);

struct ModelStats {
  // One frame with the recurrent head run once (carried state); a sliding window of L frames
  // runs the recurrent ops L times: add (L - 1) * recurrent_macs.
  int64_t macs = 0;
  int64_t recurrent_macs = 0;
  int64_t params = 0;        // elements of all constant tensors, each once
  int64_t weight_bytes = 0;  // bytes of all buffers
};

ModelStats ComputeModelStats(const Model& model);

}  // namespace kestrel

#endif  // KESTREL_MODEL_STATS_H_
