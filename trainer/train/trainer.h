// Training runs: `kestrel train` and `kestrel eval` call these; no libtorch in this header.
//
// A run directory holds
//   config.json         the full TrainConfig
//   checkpoint.pt       the latest checkpoint (checkpoint.h), replaced atomically
//   best.pt             with a validation split: the checkpoint of the epoch the run's
//                       val_selection picks (checkpoint_selection.h, on eval::SelectionScore),
//                       what eval and export use
//   refit/, refit.pt    with refit: once the run has ended, the same configuration trained
//                       again from step 0 on every training frame (the validation frames too)
//                       and stopped after best.pt's epoch, in a run directory of its own;
//                       refit.pt is its last checkpoint, and then what eval and export use
//   log.csv             one row per epoch (row 0: the untrained network's test errors)
//   error_curves.png    train / test median errors per epoch
//   trajectory.png      camera centres from above: train and test truth, test predictions
// Train errors in log.csv are the medians over the epoch's own training predictions (train
// mode, augmented, every frame the loss saw); validation and test errors come from an evaluation
// pass (predictor.h) every eval_every_epochs epochs. Only the validation split chooses anything
// (best.pt, early stopping); the test split is only reported.
#ifndef KESTREL_TRAINER_TRAIN_TRAINER_H_
#define KESTREL_TRAINER_TRAIN_TRAINER_H_

#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "trainer/data/validation_split.h"
#include "trainer/eval/metrics.h"
#include "trainer/train/checkpoint_files.h"
#include "trainer/train/distributed_settings.h"
#include "trainer/train/run_log.h"
#include "trainer/train/train_config.h"

namespace kestrel::train {

struct TrainResult {
  enum class Outcome { kFinished, kReachedMaxSteps, kNonFiniteLoss, kStoppedEarly };
  Outcome outcome = Outcome::kFinished;
  std::string message;      // one line for the user
  int64_t epochs_done = 0;  // completed epochs, as the checkpoint has them
  int64_t global_step = 0;
  double images_per_second = 0;                  // frames through the optimiser per second of this session's steps
  double data_wait_share = 0;                    // share of this session's step time spent waiting for batches
  std::optional<eval::ErrorSummary> train;       // the last completed epoch's training predictions
  std::optional<eval::ErrorSummary> validation;  // the last evaluation (with a validation split)
  std::optional<eval::ErrorSummary> test;        // the last evaluation
  std::optional<LogRow> best;                    // log.csv's row of the epoch best.pt holds
  // TrainConfig::refit: the epoch refit.pt stopped at (best.pt's) and its last evaluation
  // (empty for a refit that had already finished before this session).
  struct Refit {
    int64_t epoch = 0;
    std::optional<eval::ErrorSummary> train;
    std::optional<eval::ErrorSummary> test;
  };
  std::optional<Refit> refit;
  size_t skipped_items = 0;  // bad frames left out of the train and test splits (skip_bad)
};

// Starts a new run in `run_dir` (created; it must not hold a checkpoint yet), and with
// config.refit its refit. Throws std::invalid_argument for a bad config and std::runtime_error
// for unreadable data.
//
// With distributed.world_size > 1 this process is one rank of a data-parallel group
// (data_parallel.h): every rank calls Train with its own settings; the group trains with rank
// 0's config (a rank > 0 may set only data, threads, workers and device for itself, and any
// other key it sets must equal rank 0's); batch_size is the whole group's batch; only rank 0
// writes `run_dir` (the others ignore theirs). A failed or vanished rank makes the others throw
// std::runtime_error.
TrainResult Train(const TrainConfig& config, const std::filesystem::path& run_dir,
                  const DistributedSettings& distributed = {});

// Continues `run_dir` from its checkpoint, exactly where it stopped: the same batches, random
// draws and optimiser state as an uninterrupted run. `overrides` (JSON keys of train_config.h)
// may change only what does not change the result: epochs, max_steps, threads, device, workers,
// data, checkpoint_every_steps, eval_every_epochs; anything else throws std::invalid_argument.
// The one exception is skip_bad: a run whose data went bad since it started may go on without
// the bad frames (then it no longer equals the uninterrupted run).
//
// A run directory killed before its first checkpoint has only config.json: the run starts
// again from step 0, as configured there. A run with refit goes on to its refit (trained on
// from refit/'s checkpoint, or again when best.pt moved); refit runs in one process only.
// In a group rank 0 reads the checkpoint and sends its state to the others; the world size
// may differ from the interrupted run's (batch_size stays the whole group's).
//
// The checkpoint holds a fingerprint of the training and validation frames (their recordings,
// frame numbers and labels): a resume whose data gives other frames throws
// std::invalid_argument, and so does a checkpoint whose configuration differs from the run's
// config.json in a key that may not change (another run's checkpoint), unless `resume_anyway`
// (then it says so on stderr and goes on; the result no longer equals an uninterrupted run).
TrainResult Resume(const std::filesystem::path& run_dir, const nlohmann::json& overrides,
                   const DistributedSettings& distributed = {}, bool resume_anyway = false);

// The run's training split cut as its training cut it (val_fraction, val_recordings): the frames
// it trained on, and its validation frames (empty without a validation split).
data::TrainValidationSplit SplitValidation(const TrainConfig& config, const data::Dataset& train_split);

// The frames an evaluation predicts: a split of the dataset, or kValidation, the frames the run
// held out of its training split for validation (its val_fraction / val_recordings), where
// the other splits' errors can be compared with the one that chose the checkpoint.
enum class EvalSplit { kTrain, kValidation, kTest, kAll };
std::string ToString(EvalSplit split);              // "train", "val", "test", "all"
EvalSplit ParseEvalSplit(const std::string& name);  // throws std::invalid_argument naming the choices

struct EvalOptions {
  std::filesystem::path run_dir;
  CheckpointChoice checkpoint = CheckpointChoice::kBest;
  std::string data;  // empty: the run's dataset
  EvalSplit split = EvalSplit::kTest;
  std::string device;     // empty: the run's
  int threads = 0;        // 0: every core
  bool skip_bad = false;  // leave bad frames out (data::LoadOptions::skip_bad) instead of failing
  // Also the two baselines on the same frames, from the run's training images (for kValidation
  // the frames it trained on): the mean training pose and the nearest thumbnail, and the bound
  // of the nearest training pose (eval/metrics.h).
  bool baselines = false;
};

struct EvalResult {
  eval::ErrorSummary summary;
  std::filesystem::path checkpoint_file;  // the file that was evaluated (best.pt or checkpoint.pt)
  int64_t epochs_trained = 0;
  size_t skipped_items = 0;                  // bad frames left out of the split (skip_bad)
  std::vector<std::filesystem::path> files;  // what was written into the run directory
  std::optional<eval::Baselines> baselines;  // EvalOptions::baselines
  // EvalOptions::baselines, for a checkpoint that held validation frames out of its training
  // (best.pt, checkpoint.pt of such a run) on another split than kValidation: the same baselines
  // from only the frames it trained on, the lookup with the network's own frames.
  std::optional<eval::Baselines> baselines_trained_on;
  eval::SharedOffset shared_offset;  // of the summary's errors
};

// Predicts every frame of the split with the run's checkpoint (SelectCheckpoint); throws
// std::invalid_argument for kValidation when the run has no validation split. Writes eval_<split>_frames.csv,
// eval_<split>.json (the summary), trajectory_<split>.png and error_curves.png (from log.csv)
// into the run directory.
EvalResult Evaluate(const EvalOptions& options);

}  // namespace kestrel::train

#endif  // KESTREL_TRAINER_TRAIN_TRAINER_H_
