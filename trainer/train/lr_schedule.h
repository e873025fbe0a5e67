// The learning rate of each optimiser step (train_config.h's lr_* keys). A pure function of the
// step, so a resumed run sets the same rate at every step as an uninterrupted one. No libtorch.
//
// With base rate r, W = lr_warmup_steps, T = epochs * steps_per_epoch (the run's horizon; a
// max_steps stop does not shorten it) and s the 0-based step:
//   warm-up      s < W:  r * (s + 1) / W
//   kConstant:           r
//   kCosine:             r * (f + (1 - f) * (1 + cos(pi * p)) / 2), p = (s - W) / max(1, T - 1 - W) in [0, 1],
//                        f = lr_final_ratio (the rate at the last step is f * r)
//   kStep:               r * gamma^floor(s / (lr_step_epochs * steps_per_epoch))
#ifndef KESTREL_TRAINER_TRAIN_LR_SCHEDULE_H_
#define KESTREL_TRAINER_TRAIN_LR_SCHEDULE_H_

#include <cstdint>

#include "trainer/train/train_config.h"

namespace kestrel::train {

double LearningRateAt(const TrainConfig& config, int64_t step, int64_t steps_per_epoch);

}  // namespace kestrel::train

#endif  // KESTREL_TRAINER_TRAIN_LR_SCHEDULE_H_
