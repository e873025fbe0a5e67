// The pose losses of PoseNet (fixed beta) and of Kendall & Cipolla 2017 (learnable
// homoscedastic weights), summed over the main head and the auxiliary heads.
//
// Per frame: Lx = |x - x'|, Lq = |q / |q| - q'| (L1 or Euclidean norm, train_config.h), with q
// the predicted quaternion normalised to unit length before the difference and q' the unit
// label (w >= 0). PoseNet's Caffe loss left q unnormalised in training and normalised it only at
// test time; normalising in the loss stops the network from shrinking |q| to lower Lq and
// measures the same quaternion that evaluation and export use. Lx and Lq are means over the
// frames the loss sees (every step of a window, or the last only).
#ifndef KESTREL_TRAINER_TRAIN_LOSS_H_
#define KESTREL_TRAINER_TRAIN_LOSS_H_

#include <torch/torch.h>

#include "trainer/model/posenet.h"
#include "trainer/train/train_config.h"

namespace kestrel::train {

struct PoseLossOptions {
  TORCH_ARG(LossKind, kind) = LossKind::kLearnable;
  TORCH_ARG(LossNorm, norm) = LossNorm::kL1;
  TORCH_ARG(double, beta) = 500;
  TORCH_ARG(double, sx_init) = 0;
  TORCH_ARG(double, sq_init) = -3;
};

struct PoseLossTerms {
  torch::Tensor total;        // what is minimised
  torch::Tensor position;     // mean Lx (m)
  torch::Tensor orientation;  // mean Lq
};

// Holds sx and sq as parameters (kLearnable only), so the optimiser trains them and the
// checkpoint saves them.
class PoseLossImpl : public torch::nn::Module {
 public:
  explicit PoseLossImpl(PoseLossOptions options = {});
  // predicted [..., 3] / [..., 4], truth the same shapes.
  PoseLossTerms forward(const model::PosePrediction& predicted, const torch::Tensor& true_position,
                        const torch::Tensor& true_orientation);

  PoseLossOptions options;
  torch::Tensor sx;  // undefined for kBeta
  torch::Tensor sq;
};
TORCH_MODULE(PoseLoss);

// The training loss of one batch: the main head plus aux_weight times each auxiliary head, on
// every step of the window or on the last only. Truth: [B, L, 3] and [B, L, 4].
PoseLossTerms NetworkLoss(PoseLoss& loss, const model::PoseNetOutput& output, const torch::Tensor& true_position,
                          const torch::Tensor& true_orientation, bool all_steps, double aux_weight);

}  // namespace kestrel::train

#endif  // KESTREL_TRAINER_TRAIN_LOSS_H_
