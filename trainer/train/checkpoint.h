// The network a TrainConfig describes, and checkpoints of a training run.
//
// RUN_DIR/checkpoint.pt is one libtorch archive (torch::serialize::OutputArchive):
//   "model"           PoseNet parameters and buffers, named as in posenet.h
//                     ("backbone.conv1.conv.weight", "lstm_head.position_cell.weight_ih", ...)
//   "loss"            PoseLoss parameters (sx, sq; empty for the beta loss)
//   "optimizer"       Adam's state
//   "epoch", "step_in_epoch", "global_step"   int64 scalars: where training goes on
//   "rng_cpu", "rng_device"                    generator states (rng_device on CUDA only)
//   "config"          the TrainConfig as a JSON string (train_config.h)
// It is written to a temporary file and renamed over the old one, so a crash never leaves a
// half-written checkpoint.
#ifndef KESTREL_TRAINER_TRAIN_CHECKPOINT_H_
#define KESTREL_TRAINER_TRAIN_CHECKPOINT_H_

#include <cstdint>
#include <filesystem>

#include <torch/torch.h>

#include "trainer/model/posenet.h"
#include "trainer/train/loss.h"
#include "trainer/train/train_config.h"

namespace kestrel::train {

model::PoseNetOptions ModelOptions(const TrainConfig& config);
PoseLossOptions LossOptions(const TrainConfig& config);

struct TrainingState {
  int64_t epoch = 0;          // the epoch in progress (0-based)
  int64_t step_in_epoch = 0;  // optimiser steps already done in it
  int64_t global_step = 0;    // optimiser steps in all
};

inline std::filesystem::path CheckpointPath(const std::filesystem::path& run_dir) { return run_dir / "checkpoint.pt"; }

void SaveCheckpoint(const std::filesystem::path& file, const TrainConfig& config, model::PoseNet& model, PoseLoss& loss,
                    torch::optim::Optimizer& optimizer, const TrainingState& state, const torch::Device& device);

// The config stored in a checkpoint. Throws std::runtime_error naming the file.
TrainConfig ReadCheckpointConfig(const std::filesystem::path& file);

// Restores the model (always) and, when given, the loss, the optimiser and the generators, onto
// `device`. Throws std::runtime_error naming the file and what did not fit.
TrainingState LoadCheckpoint(const std::filesystem::path& file, model::PoseNet& model, PoseLoss* loss,
                             torch::optim::Optimizer* optimizer, const torch::Device& device);

}  // namespace kestrel::train

#endif  // KESTREL_TRAINER_TRAIN_CHECKPOINT_H_
