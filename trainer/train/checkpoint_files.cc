#include "trainer/train/checkpoint_files.h"

#include <stdexcept>

namespace kestrel::train {

std::string ToString(CheckpointChoice choice) {
  switch (choice) {
    case CheckpointChoice::kBest:
      return "best";
    case CheckpointChoice::kValidated:
      return "validated";
    case CheckpointChoice::kLast:
      return "last";
  }
  return "?";
}

CheckpointChoice ParseCheckpointChoice(const std::string& name) {
  for (CheckpointChoice choice : {CheckpointChoice::kBest, CheckpointChoice::kValidated, CheckpointChoice::kLast}) {
    if (name == ToString(choice)) return choice;
  }
  throw std::invalid_argument("unknown checkpoint choice '" + name + "' (best, validated, last)");
}

std::filesystem::path SelectCheckpoint(const std::filesystem::path& run_dir, CheckpointChoice choice) {
  const std::filesystem::path last = CheckpointPath(run_dir);
  switch (choice) {
    case CheckpointChoice::kBest:
      if (std::filesystem::exists(RefitCheckpointPath(run_dir))) return RefitCheckpointPath(run_dir);
      [[fallthrough]];
    case CheckpointChoice::kValidated:
      if (std::filesystem::exists(BestCheckpointPath(run_dir))) return BestCheckpointPath(run_dir);
      break;
    case CheckpointChoice::kLast:
      break;
  }
  if (!std::filesystem::exists(last))
    throw std::runtime_error(last.string() + ": no checkpoint (is this a run directory?)");
  return last;
}

}  // namespace kestrel::train
