#include "kestrel/model_stats.h"
#include "kestrel/schema/kestrel_model_generated.h"
#include "ops/operator.h"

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
  stats.macs = ops::OperatorDefOf(op.options_type())->macs(model, op);
  return stats;
}

OperatorDescription DescribeOperator(const Model& model, const fb::Operator& op) {
  OperatorDescription description;
  ops::OperatorDefOf(op.options_type())->describe(model, op, description.text, sizeof description.text);
  return description;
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
