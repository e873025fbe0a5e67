#include "kestrel/model_stats.h"
#include "kestrel/schema/kestrel_model_generated.h"

namespace kestrel {

OperatorStats ComputeOperatorStats(const Model& model, const fb::Operator& op) {
  OperatorStats stats;
  const auto& inputs = *op.inputs();
  for (const int32_t input : inputs) {
    const fb::Tensor& t = model.tensor(input);
    if (t.buffer() == 0) continue;
    stats.params += ElementCount(t);
    stats.weight_bytes += static_cast<int64_t>(TensorBytes(t));
  }
  const fb::Tensor& output = model.tensor(op.outputs()->Get(0));
  switch (op.options_type()) {
    case fb::OperatorOptions::Conv2DOptions: {
      // Every output element is a dot product over kernel_h * kernel_w * in_channels (the filter's
      // row; taps in the padding are counted too, as the usual GoogLeNet figure does).
      const auto& filter = *model.tensor(inputs.Get(1)).shape();
      stats.macs = ElementCount(output) * int64_t{filter.Get(1)} * filter.Get(2) * filter.Get(3);
      break;
    }
    case fb::OperatorOptions::FullyConnectedOptions:
      stats.macs = ElementCount(model.tensor(inputs.Get(1)));
      break;
    case fb::OperatorOptions::LstmCellOptions:
      stats.macs = ElementCount(model.tensor(inputs.Get(1))) + ElementCount(model.tensor(inputs.Get(2)));
      break;
    default:
      break;
  }
  return stats;
}

ModelStats ComputeModelStats(const Model& model) {
  ModelStats stats;
  for (int s = 0; s < kStageCount; ++s) {
    const Stage stage = static_cast<Stage>(s);
    for (int32_t i = 0; i < model.operator_count(stage); ++i) {
      const OperatorStats op = ComputeOperatorStats(model, model.op(stage, i));
      stats.macs += op.macs;
      if (stage == Stage::kRecurrent) stats.recurrent_macs += op.macs;
    }
  }
  // Parameters: each constant tensor once, however many operators read it.
  for (int32_t t = 0; t < model.tensor_count(); ++t) {
    if (model.tensor(t).buffer() != 0) stats.params += ElementCount(model.tensor(t));
  }
  for (const fb::Buffer* buffer : *model.fb().buffers()) {
    if (buffer->data() != nullptr) stats.weight_bytes += buffer->data()->size();
  }
  return stats;
}

}  // namespace kestrel
