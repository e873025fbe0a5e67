// Data-parallel training: what the training loop (trainer.cc) does differently when N > 1
// processes train one network together (training_group.h joins them). The group computes what
// one process computes with the same TrainConfig; world size only changes who does the work.
//
// - Batches: batch_size is the whole group's batch per optimiser step. Rank r trains on part r
//   of every batch of the one epoch plan (batch_loader.h's shards): the parts of all ranks are
//   exactly the single-process batches, augmentation included (drawn per sample).
// - Gradients: rank r back-propagates (n_r / n) L_r, its part's loss weighted by its share of
//   the batch's n samples, and SumGradients adds the gradients of all ranks (one all-reduce of
//   one flat buffer). The loss is a mean over the batch's frames plus, for the learnable loss,
//   sx + sq, so sum_r (n_r / n) L_r is the whole batch's loss and the sum of the gradients its
//   gradient. Every rank then takes the same Adam step: parameters stay equal on all ranks.
// - BatchNorm: synchronised. A training forward normalises with the mean and variance over the
//   whole batch, every rank's part (two all-reduces of per-channel sums per layer forward, one
//   backward), and every rank updates its running statistics with them: the same
//   statistics as one process's BatchNorm over the whole batch, and the same buffers on all
//   ranks. (PyTorch's DistributedDataParallel keeps per-rank statistics unless SyncBatchNorm is
//   asked for; per-rank statistics would make the result depend on the world size.)
// - Dropout: each rank draws its masks from the default generator reseeded at every step from
//   (seed, global step, rank): different masks on different ranks, and a resumed run draws
//   the same masks as an uninterrupted one without any per-rank state in the checkpoint.
//   (The masks are not those of a single process; the tests compare without dropout.)
// - Start and resume: rank 0 builds (or reads from the checkpoint) the model, sx/sq, Adam's
//   state and the position in the plan, and broadcasts them.
#ifndef KESTREL_TRAINER_TRAIN_DATA_PARALLEL_H_
#define KESTREL_TRAINER_TRAIN_DATA_PARALLEL_H_

#include <cstdint>
#include <vector>

#include <torch/torch.h>
#include <nlohmann/json.hpp>

#include "trainer/eval/metrics.h"
#include "trainer/model/posenet.h"
#include "trainer/train/checkpoint.h"
#include "trainer/train/loss.h"
#include "trainer/train/train_config.h"
#include "trainer/train/training_group.h"

namespace kestrel::train {

// Rank 0's configuration on every rank. `own` matters on rank 0 only. A rank > 0 takes rank
// 0's keys, then its own values of the machine-local keys it gives in `given` (data, threads,
// workers, device); any other key in `given` must equal rank 0's, or std::invalid_argument
// lists the keys that differ.
TrainConfig AgreeOnConfig(TrainingGroup& group, const TrainConfig& own, const nlohmann::json& given);

// Makes every ConvBnRelu in `module` (itself included) normalise training batches over the whole
// group. The group must outlive the module's training forwards.
void UseSynchronisedBatchNorm(torch::nn::Module& module, TrainingGroup& group);

// Rank 0's parameters and buffers (model and loss), and, when `with_optimizer`, Adam's state and
// `state`, on every rank.
void BroadcastFromRoot(TrainingGroup& group, model::PoseNet& model, PoseLoss& loss, torch::optim::Optimizer& optimizer,
                       bool with_optimizer, TrainingState* state);

// Sums every parameter's gradient over the ranks, in place; a gradient that only some ranks
// have (an empty part) counts as zero on the others. Returns the sum of `part_loss` (the
// weighted part losses: the whole batch's loss).
double SumGradients(TrainingGroup& group, const std::vector<torch::Tensor>& parameters, double part_loss);

// Every rank's errors, rank 0's first.
std::vector<eval::FrameError> GatherFrameErrors(TrainingGroup& group, const std::vector<eval::FrameError>& errors);

// The dropout generator's seed for `global_step` on `rank`.
uint64_t DropoutSeed(uint64_t seed, int64_t global_step, int rank);

}  // namespace kestrel::train

#endif  // KESTREL_TRAINER_TRAIN_DATA_PARALLEL_H_
