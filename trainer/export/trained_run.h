// What export and compare read from a training run: its float network as the checkpoint left it,
// and the loader settings that give the run's preprocessing of each frame without augmentation.
#ifndef KESTREL_TRAINER_EXPORT_TRAINED_RUN_H_
#define KESTREL_TRAINER_EXPORT_TRAINED_RUN_H_

#include <filesystem>

#include "trainer/data/batch_loader.h"
#include "trainer/model/posenet.h"
#include "trainer/train/train_config.h"

namespace kestrel::exporter {

struct FloatNetwork {
  train::TrainConfig config;  // the checkpoint's
  model::PoseNet net{nullptr};
};

// The network of `checkpoint` (a best.pt or checkpoint.pt) on the CPU in eval mode, libtorch
// limited to `threads` (0: every core). Throws std::runtime_error naming the file.
FloatNetwork LoadFloatNetwork(const std::filesystem::path& checkpoint, int threads);

// Frames in order, the run's input configuration, no shuffle, crop or augmentation.
data::LoaderOptions EvaluationLoader(const train::TrainConfig& config, int batch_size);

}  // namespace kestrel::exporter

#endif  // KESTREL_TRAINER_EXPORT_TRAINED_RUN_H_
