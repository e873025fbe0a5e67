#include "trainer/train/checkpoint.h"

#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "trainer/train/engine.h"
#include "trainer/util/atomic_file.h"

namespace kestrel::train {
namespace {

namespace fs = std::filesystem;

int64_t ReadInt(torch::serialize::InputArchive& archive, const char* key) {
  torch::Tensor value;
  archive.read(key, value);
  return value.item<int64_t>();
}

}  // namespace

model::PoseNetOptions ModelOptions(const TrainConfig& c) {
  return model::PoseNetOptions()
      .width_multiplier(c.width_multiplier)
      .input_height(c.input.height)
      .input_width(c.input.width)
      .input_channels(c.input.Channels())
      .input_scale(c.input.quantization.scale)
      .input_zero_point(c.input.quantization.zero_point)
      .head(c.head)
      .fc_head(model::FcHeadOptions().fc_features(c.fc_features).dropout(c.dropout))
      .lstm_head(model::LstmHeadOptions().hidden(c.lstm_hidden).dropout(c.dropout))
      .aux_heads(c.aux_heads)
      .channels_last(c.channels_last);
}

PoseLossOptions LossOptions(const TrainConfig& c) {
  return PoseLossOptions().kind(c.loss).norm(c.loss_norm).beta(c.beta).sx_init(c.sx_init).sq_init(c.sq_init);
}

std::unique_ptr<torch::optim::Adam> MakeOptimizer(const TrainConfig& c, model::PoseNet& model, PoseLoss& loss) {
  const torch::optim::AdamOptions adam =
      torch::optim::AdamOptions(c.learning_rate).betas({c.adam_beta1, c.adam_beta2}).eps(c.adam_eps);
  if (c.weight_decay == 0) {  // Adam's state is stored by position: the model's parameters, then the loss's
    std::vector<torch::Tensor> all = model->parameters();
    for (const torch::Tensor& p : loss->parameters()) all.push_back(p);
    return std::make_unique<torch::optim::Adam>(all, adam);
  }
  std::vector<torch::Tensor> matrices, others;
  for (const torch::Tensor& p : model->parameters()) (p.dim() >= 2 ? matrices : others).push_back(p);
  for (const torch::Tensor& p : loss->parameters()) others.push_back(p);
  std::vector<torch::optim::OptimizerParamGroup> groups;
  groups.emplace_back(matrices, std::make_unique<torch::optim::AdamOptions>(
                                    torch::optim::AdamOptions(adam).weight_decay(c.weight_decay)));
  groups.emplace_back(others, std::make_unique<torch::optim::AdamOptions>(adam));
  return std::make_unique<torch::optim::Adam>(std::move(groups), adam);
}

void SaveCheckpoint(const fs::path& file, const TrainConfig& config, model::PoseNet& model, PoseLoss& loss,
                    torch::optim::Optimizer& optimizer, const TrainingState& state, const torch::Device& device,
                    const std::string& data_fingerprint) {
  torch::serialize::OutputArchive archive;
  torch::serialize::OutputArchive model_archive, loss_archive, optimizer_archive;
  model->save(model_archive);
  loss->save(loss_archive);
  optimizer.save(optimizer_archive);
  archive.write("model", model_archive);
  archive.write("loss", loss_archive);
  archive.write("optimizer", optimizer_archive);
  archive.write("epoch", torch::tensor(state.epoch));
  archive.write("step_in_epoch", torch::tensor(state.step_in_epoch));
  archive.write("global_step", torch::tensor(state.global_step));
  archive.write("epoch_sums", torch::tensor({state.epoch_loss_sum, double(state.epoch_frames), state.epoch_seconds,
                                             state.epoch_wait_seconds},
                                            torch::kFloat64));
  torch::Tensor errors = torch::empty({int64_t(state.epoch_errors.size()), 2}, torch::kFloat64);
  for (size_t i = 0; i < state.epoch_errors.size(); ++i) {
    errors[int64_t(i)][0] = state.epoch_errors[i].position_m;
    errors[int64_t(i)][1] = state.epoch_errors[i].orientation_deg;
  }
  archive.write("epoch_errors", errors);
  const GeneratorStates generators = SaveGeneratorStates(device);
  archive.write("rng_cpu", generators.cpu);
  if (generators.device.defined()) archive.write("rng_device", generators.device);
  archive.write("config", c10::IValue(ToJson(config).dump()));
  archive.write("data_fingerprint", c10::IValue(data_fingerprint));

  std::string bytes;
  archive.save_to([&bytes](const void* data, size_t size) {
    bytes.append(static_cast<const char*>(data), size);
    return size;
  });
  util::WriteFileAtomically(file, bytes);
}

TrainConfig ReadCheckpointConfig(const fs::path& file) {
  if (!fs::exists(file)) throw std::runtime_error("no checkpoint " + file.string());
  try {
    torch::serialize::InputArchive archive;
    archive.load_from(file.string(), torch::kCPU);
    c10::IValue config;
    archive.read("config", config);
    return ApplyStoredJson(nlohmann::json::parse(config.toStringRef()), file.string());
  } catch (const c10::Error& e) {
    throw std::runtime_error(file.string() + ": not a Kestrel checkpoint: " + e.what_without_backtrace());
  }
}

std::string ReadCheckpointFingerprint(const fs::path& file) {
  if (!fs::exists(file)) throw std::runtime_error("no checkpoint " + file.string());
  try {
    torch::serialize::InputArchive archive;
    archive.load_from(file.string(), torch::kCPU);
    c10::IValue fingerprint;
    return archive.try_read("data_fingerprint", fingerprint) ? fingerprint.toStringRef() : std::string();
  } catch (const c10::Error& e) {
    throw std::runtime_error(file.string() + ": not a Kestrel checkpoint: " + e.what_without_backtrace());
  }
}

TrainingState LoadCheckpoint(const fs::path& file, model::PoseNet& model, PoseLoss* loss,
                             torch::optim::Optimizer* optimizer, const torch::Device& device) {
  if (!fs::exists(file)) throw std::runtime_error("no checkpoint " + file.string());
  TrainingState state;
  try {
    torch::serialize::InputArchive archive;
    archive.load_from(file.string(), device);
    torch::serialize::InputArchive model_archive;
    archive.read("model", model_archive);
    model->load(model_archive);
    if (loss != nullptr) {
      torch::serialize::InputArchive loss_archive;
      archive.read("loss", loss_archive);
      (*loss)->load(loss_archive);
    }
    if (optimizer != nullptr) {
      torch::serialize::InputArchive optimizer_archive;
      archive.read("optimizer", optimizer_archive);
      optimizer->load(optimizer_archive);
      // The archive maps every tensor onto `device`; generator states are CPU byte tensors.
      GeneratorStates generators;
      archive.read("rng_cpu", generators.cpu);
      generators.cpu = generators.cpu.cpu();
      if (device.is_cuda()) {
        archive.read("rng_device", generators.device);
        generators.device = generators.device.cpu();
      }
      RestoreGeneratorStates(generators, device);
    }
    state.epoch = ReadInt(archive, "epoch");
    state.step_in_epoch = ReadInt(archive, "step_in_epoch");
    state.global_step = ReadInt(archive, "global_step");
    torch::Tensor sums, errors;
    if (archive.try_read("epoch_sums", sums) && archive.try_read("epoch_errors", errors)) {
      sums = sums.cpu().contiguous();
      errors = errors.cpu().contiguous();
      if (sums.numel() != 4 || errors.dim() != 2 || errors.size(1) != 2) {
        throw std::runtime_error(file.string() + ": epoch_sums / epoch_errors have the wrong shape");
      }
      const double* s = sums.data_ptr<double>();
      state.epoch_loss_sum = s[0];
      state.epoch_frames = static_cast<int64_t>(s[1]);
      state.epoch_seconds = s[2];
      state.epoch_wait_seconds = s[3];
      const double* e = errors.data_ptr<double>();
      for (int64_t i = 0; i < errors.size(0); ++i) state.epoch_errors.push_back({e[2 * i], e[2 * i + 1]});
    }
  } catch (const c10::Error& e) {
    throw std::runtime_error(file.string() + ": does not fit this network: " + e.what_without_backtrace());
  }
  return state;
}

}  // namespace kestrel::train
