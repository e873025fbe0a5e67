// Where a run directory keeps its checkpoints, and which one a command reads. No libtorch.
//   checkpoint.pt  the latest (training goes on from it: --resume)
//   best.pt        the validated epoch checkpoint_selection.h picks, in a run with a validation split
//   refit.pt       with refit: the network trained again on every training frame to best.pt's
//                  epoch (refit/ is that training's own run directory)
#ifndef KESTREL_TRAINER_TRAIN_CHECKPOINT_FILES_H_
#define KESTREL_TRAINER_TRAIN_CHECKPOINT_FILES_H_

#include <filesystem>
#include <string>

namespace kestrel::train {

inline std::filesystem::path CheckpointPath(const std::filesystem::path& run_dir) { return run_dir / "checkpoint.pt"; }
inline std::filesystem::path BestCheckpointPath(const std::filesystem::path& run_dir) { return run_dir / "best.pt"; }
inline std::filesystem::path RefitCheckpointPath(const std::filesystem::path& run_dir) { return run_dir / "refit.pt"; }
inline std::filesystem::path RefitRunDir(const std::filesystem::path& run_dir) { return run_dir / "refit"; }

// kBest: the run's answer: refit.pt where the run refitted, else best.pt where it has a
// validation split, else checkpoint.pt. kValidated: best.pt (the network the validation split
// scored), else checkpoint.pt. kLast: checkpoint.pt.
enum class CheckpointChoice { kBest, kValidated, kLast };

std::string ToString(CheckpointChoice choice);  // "best", "validated", "last"
// Throws std::invalid_argument for another name.
CheckpointChoice ParseCheckpointChoice(const std::string& name);

// The file `choice` names in `run_dir`. Throws std::runtime_error when it does not exist.
std::filesystem::path SelectCheckpoint(const std::filesystem::path& run_dir, CheckpointChoice choice);

}  // namespace kestrel::train

#endif  // KESTREL_TRAINER_TRAIN_CHECKPOINT_FILES_H_
