#include "trainer/export/trained_run.h"

#include <torch/torch.h>

#include "trainer/train/checkpoint.h"
#include "trainer/train/engine.h"

namespace kestrel::exporter {

FloatNetwork LoadFloatNetwork(const std::filesystem::path& checkpoint, int threads) {
  FloatNetwork network;
  network.config = train::ReadCheckpointConfig(checkpoint);
  train::EngineSettings engine;
  engine.threads = threads;
  train::ConfigureEngine(engine);
  network.net = model::PoseNet(train::ModelOptions(network.config));
  train::LoadCheckpoint(checkpoint, network.net, nullptr, nullptr, torch::kCPU);
  network.net->eval();
  return network;
}

data::LoaderOptions EvaluationLoader(const train::TrainConfig& config, int batch_size) {
  data::LoaderOptions options;
  options.batch_size = batch_size;
  options.shuffle = false;
  options.random_crop = false;
  options.input = config.input;
  options.workers = config.workers;
  return options;
}

}  // namespace kestrel::exporter
