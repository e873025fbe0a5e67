#include "trainer/train/checkpoint_files.h"

#include <stdexcept>

namespace kestrel::train {

std::string ToString(CheckpointChoice choice) {
  switch (choice) {
    case CheckpointChoice::kBest:
      return "best";
    case CheckpointChoice::kLast:
      return "last";
  }
  return "?";
}

CheckpointChoice ParseCheckpointChoice(const std::string& name) {
  if (name == "best") return CheckpointChoice::kBest;
  if (name == "last") return CheckpointChoice::kLast;
  throw std::invalid_argument("unknown checkpoint choice '" + name + "' (best, last)");
}

std::filesystem::path SelectCheckpoint(const std::filesystem::path& run_dir, CheckpointChoice choice) {
  const std::filesystem::path last = CheckpointPath(run_dir);
  switch (choice) {
    case CheckpointChoice::kBest: {
      const std::filesystem::path best = BestCheckpointPath(run_dir);
      if (std::filesystem::exists(best)) return best;
      break;
    }
    case CheckpointChoice::kLast:
      break;
  }
  if (!std::filesystem::exists(last))
    throw std::runtime_error(last.string() + ": no checkpoint (is this a run directory?)");
  return last;
}

}  // namespace kestrel::train
