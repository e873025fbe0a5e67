#include "trainer/train/checkpoint_selection.h"

#include <cmath>

namespace kestrel::train {

bool CheckpointSelection::Offer(const LogRow& row) {
  if (!std::isfinite(row.val_score) || row.epoch == 0) return false;
  const bool lower = !lowest_ || row.val_score < lowest_->val_score;
  if (lower) {
    lowest_ = row;
    evaluations_since_lowest_ = 0;
  } else {
    ++evaluations_since_lowest_;
  }
  bool hold = lower;
  switch (rule_) {
    case ValSelection::kLowest:
      break;
    case ValSelection::kWithinError: {
      // A log written before val_score_se existed has none: the band is empty, as in kLowest.
      const double band = std::isfinite(lowest_->val_score_se) ? lowest_->val_score_se : 0;
      hold = row.val_score <= lowest_->val_score + band;
      break;
    }
  }
  if (hold) held_ = row;
  return hold;
}

}  // namespace kestrel::train
