#include "trainer/train/lr_schedule.h"

#include <algorithm>
#include <cmath>

namespace kestrel::train {

double LearningRateAt(const TrainConfig& c, int64_t step, int64_t steps_per_epoch) {
  const double base = c.learning_rate;
  if (step < c.lr_warmup_steps) return base * static_cast<double>(step + 1) / static_cast<double>(c.lr_warmup_steps);
  switch (c.lr_schedule) {
    case LrSchedule::kConstant:
      return base;
    case LrSchedule::kCosine: {
      const int64_t horizon = int64_t{c.epochs} * steps_per_epoch;
      const double span = static_cast<double>(std::max<int64_t>(1, horizon - 1 - c.lr_warmup_steps));
      const double progress = std::clamp(static_cast<double>(step - c.lr_warmup_steps) / span, 0.0, 1.0);
      const double f = c.lr_final_ratio;
      return base * (f + (1 - f) * 0.5 * (1 + std::cos(M_PI * progress)));
    }
    case LrSchedule::kStep: {
      const int64_t period = std::max<int64_t>(1, int64_t{c.lr_step_epochs} * steps_per_epoch);
      return base * std::pow(c.lr_step_gamma, static_cast<double>(step / period));
    }
  }
  return base;
}

}  // namespace kestrel::train
