// Where a run directory keeps its checkpoints, and which one a command reads. No libtorch.
//   checkpoint.pt  the latest (training goes on from it: --resume)
//   best.pt        the validated epoch checkpoint_selection.h picks, in a run with a validation split
#ifndef KESTREL_TRAINER_TRAIN_CHECKPOINT_FILES_H_
#define KESTREL_TRAINER_TRAIN_CHECKPOINT_FILES_H_

#include <filesystem>
#include <string>

namespace kestrel::train {

inline std::filesystem::path CheckpointPath(const std::filesystem::path& run_dir) { return run_dir / "checkpoint.pt"; }
inline std::filesystem::path BestCheckpointPath(const std::filesystem::path& run_dir) { return run_dir / "best.pt"; }

// kBest: best.pt where the run has one, else checkpoint.pt (a run without a validation split
// has nothing to choose by). kLast: checkpoint.pt.
enum class CheckpointChoice { kBest, kLast };

std::string ToString(CheckpointChoice choice);  // "best", "last"
// Throws std::invalid_argument for another name.
CheckpointChoice ParseCheckpointChoice(const std::string& name);

// The file `choice` names in `run_dir`. Throws std::runtime_error when it does not exist.
std::filesystem::path SelectCheckpoint(const std::filesystem::path& run_dir, CheckpointChoice choice);

}  // namespace kestrel::train

#endif  // KESTREL_TRAINER_TRAIN_CHECKPOINT_FILES_H_
