#include "trainer/train/loss.h"

namespace kestrel::train {
namespace {

// Per-frame norm of the last dimension.
torch::Tensor FrameNorm(const torch::Tensor& difference, LossNorm norm) {
  return norm == LossNorm::kL1 ? difference.abs().sum(-1) : difference.norm(2, {-1});
}

}  // namespace

PoseLossImpl::PoseLossImpl(PoseLossOptions options_) : options(options_) {
  if (options.kind() == LossKind::kLearnable) {
    sx = register_parameter("sx", torch::full({}, options.sx_init()));
    sq = register_parameter("sq", torch::full({}, options.sq_init()));
  }
}

PoseLossTerms PoseLossImpl::forward(const model::PosePrediction& predicted, const torch::Tensor& true_position,
                                    const torch::Tensor& true_orientation) {
  namespace F = torch::nn::functional;
  const torch::Tensor unit_orientation = F::normalize(predicted.orientation, F::NormalizeFuncOptions().dim(-1));
  PoseLossTerms terms;
  terms.position = FrameNorm(predicted.position - true_position, options.norm()).mean();
  terms.orientation = FrameNorm(unit_orientation - true_orientation, options.norm()).mean();
  if (options.kind() == LossKind::kLearnable) {
    terms.total = terms.position * torch::exp(-sx) + sx + terms.orientation * torch::exp(-sq) + sq;
  } else {
    terms.total = terms.position + options.beta() * terms.orientation;
  }
  return terms;
}

PoseLossTerms NetworkLoss(PoseLoss& loss, const model::PoseNetOutput& output, const torch::Tensor& true_position,
                          const torch::Tensor& true_orientation, bool all_steps, double aux_weight) {
  // The steps the loss sees: all of them, or the last one of each window.
  auto steps = [all_steps](const torch::Tensor& t) { return all_steps ? t : t.narrow(1, t.size(1) - 1, 1); };
  auto head_loss = [&](const model::PosePrediction& p) {
    return loss->forward({steps(p.position), steps(p.orientation)}, steps(true_position), steps(true_orientation));
  };
  PoseLossTerms terms = head_loss(output.pose);
  for (const model::PosePrediction& aux : output.aux) terms.total = terms.total + aux_weight * head_loss(aux).total;
  return terms;
}

}  // namespace kestrel::train
