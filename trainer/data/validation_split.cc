#include "trainer/data/validation_split.h"

#include <algorithm>
#include <cmath>
#include <set>
#include <stdexcept>

namespace kestrel::data {

TrainValidationSplit SplitValidation(const Dataset& train_split, const ValidationOptions& options) {
  if (!(options.fraction >= 0 && options.fraction < 1)) {
    throw std::invalid_argument("validation split: fraction " + std::to_string(options.fraction) +
                                " must lie in [0, 1)");
  }
  const std::string where = train_split.root.string() + " (train split)";
  std::set<std::string> present;
  for (const FrameRecord& f : train_split.frames) present.insert(f.recording);
  const std::set<std::string> named(options.recordings.begin(), options.recordings.end());
  for (const std::string& name : named) {
    if (present.count(name) == 0) {
      throw std::invalid_argument("validation split: " + where + " has no recording '" + name + "'");
    }
  }

  TrainValidationSplit split;
  split.train.root = split.validation.root = train_split.root;
  split.train.format = split.validation.format = train_split.format;
  split.train.split = split.validation.split = train_split.split;
  split.train.skipped = train_split.skipped;
  const std::vector<FrameRecord>& frames = train_split.frames;
  const size_t min_frames = static_cast<size_t>(std::max(1, options.min_frames));
  for (size_t begin = 0; begin < frames.size();) {
    size_t end = begin;
    while (end < frames.size() && frames[end].recording == frames[begin].recording) ++end;
    const std::string& recording = frames[begin].recording;
    const size_t n = end - begin;
    size_t held_out = 0;
    if (named.count(recording) > 0) {
      held_out = n;
    } else if (options.fraction > 0) {
      held_out = std::max(min_frames, static_cast<size_t>(std::ceil(options.fraction * static_cast<double>(n))));
      if (held_out + min_frames > n) {
        throw std::invalid_argument("validation split: recording '" + recording + "' of " + where + " has " +
                                    std::to_string(n) + " frames, too few for a validation tail of " +
                                    std::to_string(held_out) + " and a training window of " +
                                    std::to_string(min_frames));
      }
    }
    const size_t cut = end - held_out;
    split.train.frames.insert(split.train.frames.end(), frames.begin() + begin, frames.begin() + cut);
    split.validation.frames.insert(split.validation.frames.end(), frames.begin() + cut, frames.begin() + end);
    begin = end;
  }
  if (split.train.frames.empty()) {
    throw std::invalid_argument("validation split: every frame of " + where +
                                " went to validation; leave a recording for training");
  }
  return split;
}

}  // namespace kestrel::data
