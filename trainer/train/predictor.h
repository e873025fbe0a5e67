// The poses a network predicts for every frame of a dataset: eval mode, no augmentation,
// centred crops, the same integer preprocessing as training.
//
// The backbone runs once per frame. The FC head predicts each frame from its own features. The
// LSTM head runs over windows of L consecutive frames of one recording from a zero state, as in
// training: frame t takes the last step of the window that ends at t; the first L - 1 frames of
// a recording, which no full window ends at, take their steps of the recording's first window (a
// recording shorter than L is one shorter window).
#ifndef KESTREL_TRAINER_TRAIN_PREDICTOR_H_
#define KESTREL_TRAINER_TRAIN_PREDICTOR_H_

#include <string>
#include <vector>

#include <torch/torch.h>

#include "trainer/data/dataset.h"
#include "trainer/geometry/pose.h"
#include "trainer/model/posenet.h"
#include "trainer/train/train_config.h"

namespace kestrel::train {

// A pose from one network output: the position as is, the quaternion (w, x, y, z) normalised
// with w >= 0.
geometry::CameraPose ToCameraPose(const float* position, const float* orientation);

class TrainingGroup;

// One pose per frame of `dataset`, in its order. Uses config's input, batch size, workers and
// sequence length. `progress_label` empty: no progress line. With a `group` (data-parallel
// training, training_group.h) each rank runs the backbone on frames rank, rank + N, ... only and
// the feature rows are summed over the group (every row is zero on all ranks but one, so the
// sum is exact): every rank returns every pose.
std::vector<geometry::CameraPose> PredictPoses(model::PoseNet& model, const data::Dataset& dataset,
                                               const TrainConfig& config, const torch::Device& device,
                                               const std::string& progress_label = "", TrainingGroup* group = nullptr);

}  // namespace kestrel::train

#endif  // KESTREL_TRAINER_TRAIN_PREDICTOR_H_
