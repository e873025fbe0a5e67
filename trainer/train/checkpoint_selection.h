// Which validated epoch best.pt holds, and how long since the validation score last improved
// (early stopping). One rule for the live run and for a resumed one, which replays log.csv.
//
// kLowest keeps the epoch with the lowest validation score. kWithinError keeps the latest epoch
// whose score is within one standard error (log.csv's val_score_se) of the lowest score so far:
// on a small validation split the lowest of many noisy scores is mostly the luckiest sample,
// and a later epoch of a decaying schedule that the split cannot tell apart from it is the
// better guess (Breiman's one-standard-error rule, with "later" where his has "simpler").
#ifndef KESTREL_TRAINER_TRAIN_CHECKPOINT_SELECTION_H_
#define KESTREL_TRAINER_TRAIN_CHECKPOINT_SELECTION_H_

#include <optional>

#include "trainer/train/run_log.h"
#include "trainer/train/train_config.h"

namespace kestrel::train {

class CheckpointSelection {
 public:
  explicit CheckpointSelection(ValSelection rule) : rule_(rule) {}

  // An evaluated epoch; true when best.pt should hold it from now on. Rows without a finite
  // validation score, and row 0 (the untrained network), are never held.
  bool Offer(const LogRow& row);

  const std::optional<LogRow>& held() const { return held_; }      // the epoch best.pt holds
  const std::optional<LogRow>& lowest() const { return lowest_; }  // the lowest score so far
  // Evaluations since the lowest score last fell: what early stopping counts.
  int evaluations_since_lowest() const { return evaluations_since_lowest_; }

 private:
  ValSelection rule_;
  std::optional<LogRow> held_;
  std::optional<LogRow> lowest_;
  int evaluations_since_lowest_ = 0;
};

}  // namespace kestrel::train

#endif  // KESTREL_TRAINER_TRAIN_CHECKPOINT_SELECTION_H_
