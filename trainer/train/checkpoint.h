// The network, loss and optimiser a TrainConfig describes, and checkpoints of a training run.
//
// RUN_DIR/checkpoint.pt (and best.pt, checkpoint_files.h) is one libtorch archive (torch::serialize::OutputArchive):
//   "model"           PoseNet parameters and buffers, named as in posenet.h
//                     ("backbone.conv1.conv.weight", "lstm_head.position_cell.weight_ih", ...)
//   "loss"            PoseLoss parameters (sx, sq; empty for the beta loss)
//   "optimizer"       Adam's state
//   "epoch", "step_in_epoch", "global_step"   int64 scalars: where training goes on
//   "epoch_sums"      float64 [loss, frames, seconds, wait seconds] of the epoch's steps so far
//   "epoch_errors"    float64 [n, 2]: position (m) and orientation (deg) error of each frame
//                     the loss saw in the epoch so far (both absent in older checkpoints)
//   "rng_cpu", "rng_device"                    generator states (rng_device on CUDA only)
//   "config"          the TrainConfig as a JSON string (train_config.h)
//   "data_fingerprint"  the frames the run trains and validates on, as a string (trainer.cc;
//                     absent in older checkpoints): a resume on other frames is refused
// It is written atomically (trainer/util/atomic_file.h): a crash never leaves a half-written
// checkpoint.
#ifndef KESTREL_TRAINER_TRAIN_CHECKPOINT_H_
#define KESTREL_TRAINER_TRAIN_CHECKPOINT_H_

#include <cstdint>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include <torch/torch.h>

#include "trainer/eval/metrics.h"
#include "trainer/model/posenet.h"
#include "trainer/train/checkpoint_files.h"
#include "trainer/train/loss.h"
#include "trainer/train/train_config.h"

namespace kestrel::train {

model::PoseNetOptions ModelOptions(const TrainConfig& config);
PoseLossOptions LossOptions(const TrainConfig& config);

// Adam over the model's and the loss's parameters. With weight_decay > 0 it decays only the
// convolution, LSTM and linear matrices (parameters of two or more dimensions): a bias or a
// BatchNorm scale has no size to shrink towards, and decaying the loss's sx, sq would pull its
// weighting of position against orientation towards 1. Without decay it is one group, as
// before decay had groups, so that the checkpoints written then load.
std::unique_ptr<torch::optim::Adam> MakeOptimizer(const TrainConfig& config, model::PoseNet& model, PoseLoss& loss);

struct TrainingState {
  int64_t epoch = 0;          // the epoch in progress (0-based)
  int64_t step_in_epoch = 0;  // optimiser steps already done in it
  int64_t global_step = 0;    // optimiser steps in all
  // What the epoch's steps so far measured, so that the log row of an epoch a resume finishes
  // covers all of its steps.
  double epoch_loss_sum = 0;
  int64_t epoch_frames = 0;
  double epoch_seconds = 0;
  double epoch_wait_seconds = 0;
  std::vector<eval::FrameError> epoch_errors;
};

void SaveCheckpoint(const std::filesystem::path& file, const TrainConfig& config, model::PoseNet& model, PoseLoss& loss,
                    torch::optim::Optimizer& optimizer, const TrainingState& state, const torch::Device& device,
                    const std::string& data_fingerprint);

// The data fingerprint stored in a checkpoint; empty for one written before they were. Throws
// std::runtime_error naming the file.
std::string ReadCheckpointFingerprint(const std::filesystem::path& file);

// The config stored in a checkpoint. Throws std::runtime_error naming the file.
TrainConfig ReadCheckpointConfig(const std::filesystem::path& file);

// Restores the model (always) and, when given, the loss, the optimiser and the generators, onto
// `device`. Throws std::runtime_error naming the file and what did not fit.
TrainingState LoadCheckpoint(const std::filesystem::path& file, model::PoseNet& model, PoseLoss* loss,
                             torch::optim::Optimizer* optimizer, const torch::Device& device);

}  // namespace kestrel::train

#endif  // KESTREL_TRAINER_TRAIN_CHECKPOINT_H_
