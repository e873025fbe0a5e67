// A validation split carved from a dataset's training split, so that checkpoints and settings
// are chosen on frames the test split never lends (train_config.h: val_fraction,
// val_recordings).
//
// Per recording of the training split, in frame order: a recording named in `recordings` goes
// to validation whole; of every other recording the last ceil(fraction * n) of its n frames do
// (whole windows at its end: at least `min_frames` of them, and at least `min_frames` stay for
// training). The frames keep their records (recording, frame number, segment), so windows and
// the LSTM's sliding prediction treat the validation tail as the recording it came from.
#ifndef KESTREL_TRAINER_DATA_VALIDATION_SPLIT_H_
#define KESTREL_TRAINER_DATA_VALIDATION_SPLIT_H_

#include <string>
#include <vector>

#include "trainer/data/dataset.h"

namespace kestrel::data {

struct ValidationOptions {
  double fraction = 0;                  // in [0, 1)
  std::vector<std::string> recordings;  // recordings that are validation frames only
  int min_frames = 1;                   // the sequence length: a window must fit on both sides
};

struct TrainValidationSplit {
  Dataset train;       // split kTrain, the frames left for training
  Dataset validation;  // split kTrain too (it came from there); empty when no option asks
};

// Throws std::invalid_argument naming the recording when a named one does not exist, when a
// recording is too short for its validation tail and a training window, or when no training
// frame would be left.
TrainValidationSplit SplitValidation(const Dataset& train_split, const ValidationOptions& options);

}  // namespace kestrel::data

#endif  // KESTREL_TRAINER_DATA_VALIDATION_SPLIT_H_
