#include "trainer/train/data_parallel.h"

#include <algorithm>
#include <array>
#include <cstdint>
#include <random>
#include <set>
#include <stdexcept>
#include <string>

namespace kestrel::train {
namespace {

// Keys a process may set for itself: where its copy of the data is, its cores, its GPU.
const std::set<std::string>& MachineLocalKeys() {
  static const std::set<std::string> keys = {"data", "threads", "workers", "device"};
  return keys;
}

constexpr std::array<int64_t, 3> kNHW = {0, 2, 3};

torch::Tensor PerChannel(const torch::Tensor& values) { return values.view({1, -1, 1, 1}); }

// BatchNorm2d's training backward over the whole group, as an autograd function (forward and
// the formulas: SynchronisedBatchNorm). The group outlives every graph (UseSynchronisedBatchNorm).
class SynchronisedBatchNormFunction : public torch::autograd::Function<SynchronisedBatchNormFunction> {
 public:
  static torch::Tensor forward(torch::autograd::AutogradContext* context, const torch::Tensor& x,
                               const torch::Tensor& weight, const torch::Tensor& bias, const torch::Tensor& mean,
                               const torch::Tensor& inverse_std, double count, TrainingGroup* group) {
    context->save_for_backward({x, weight, mean, inverse_std});
    context->saved_data["count"] = count;
    context->saved_data["group"] = static_cast<int64_t>(reinterpret_cast<intptr_t>(group));
    // y = x * scale + shift, libtorch's CPU kernel's form.
    const torch::Tensor scale = inverse_std * weight.to(torch::kDouble);
    const torch::Tensor shift = bias.to(torch::kDouble) - mean * scale;
    return torch::addcmul(PerChannel(shift.to(x.scalar_type())), x, PerChannel(scale.to(x.scalar_type())));
  }

  static torch::autograd::variable_list backward(torch::autograd::AutogradContext* context,
                                                 torch::autograd::variable_list gradients) {
    const torch::autograd::variable_list saved = context->get_saved_variables();
    const torch::Tensor& x = saved[0];
    const torch::Tensor& weight = saved[1];
    const torch::Tensor& mean = saved[2];
    const torch::Tensor& inverse_std = saved[3];
    const double count = context->saved_data["count"].toDouble();
    auto* group = reinterpret_cast<TrainingGroup*>(static_cast<intptr_t>(context->saved_data["group"].toInt()));
    const int64_t channels = x.size(1);

    const torch::Tensor dy = gradients[0].to(torch::kDouble);
    const torch::Tensor centred = x.to(torch::kDouble) - PerChannel(mean);
    const torch::Tensor local = torch::cat({dy.sum(kNHW), (dy * centred).sum(kNHW)});
    torch::Tensor sums = local.clone();
    group->SumInPlace(sums);
    const torch::Tensor mean_dy = sums.slice(0, 0, channels) / count;
    const torch::Tensor mean_dy_centred = sums.slice(0, channels, 2 * channels) / count;
    const torch::Tensor dx = (dy - PerChannel(mean_dy) - centred * PerChannel(inverse_std.square() * mean_dy_centred)) *
                             PerChannel(inverse_std * weight.to(torch::kDouble));
    // This rank's share of dw and db; SumGradients adds the ranks' shares.
    const torch::Tensor dw = local.slice(0, channels, 2 * channels) * inverse_std;
    const torch::Tensor db = local.slice(0, 0, channels);
    return {dx.to(x.scalar_type()),
            dw.to(weight.scalar_type()),
            db.to(weight.scalar_type()),
            torch::Tensor(),
            torch::Tensor(),
            torch::Tensor(),
            torch::Tensor()};
  }
};

// BatchNorm2d's training forward with the statistics of the whole group's batch. Per channel c,
// over N, H, W of every rank's part (n values in all), each sum added up across the ranks in
// double, in two passes as libtorch's CPU kernel does (the one-pass E[x^2] - mean^2 cancels
// the digits of the variance when |mean| >> std, as deep in a randomly initialised network):
//   mean = sum x / n,   var = sum (x - mean)^2 / n,   invstd = 1 / sqrt(var + eps)
//   y = (x - mean) invstd w + b
// and the backward pass, from the group's sums of dy and dy (x - mean):
//   dx = (dy - sum dy / n - (x - mean) invstd^2 sum dy (x - mean) / n) invstd w
//   dw = sum dy (x - mean) invstd,   db = sum dy.
// Three all-reduces per layer and step. The running statistics get BatchNorm's update with the
// group's mean and unbiased variance (n / (n - 1) var), the same on every rank.
torch::Tensor SynchronisedBatchNorm(torch::nn::BatchNorm2dImpl& bn, const torch::Tensor& x, TrainingGroup& group) {
  TORCH_CHECK(x.dim() == 4, "SynchronisedBatchNorm expects NCHW input, got ", x.sizes());
  TORCH_CHECK(bn.options.affine(), "SynchronisedBatchNorm expects an affine BatchNorm");
  const int64_t channels = x.size(1);
  torch::Tensor mean, variance;
  double count = 0;
  {
    torch::NoGradGuard no_grad;
    const torch::Tensor values = x.detach().to(torch::kDouble);
    torch::Tensor sums =
        torch::cat({values.sum(kNHW), torch::full({1}, static_cast<double>(x.numel() / channels), values.options())});
    group.SumInPlace(sums);
    count = sums[channels].item<double>();
    mean = sums.slice(0, 0, channels) / count;
    torch::Tensor squares = (values - PerChannel(mean)).square().sum(kNHW);
    group.SumInPlace(squares);
    variance = squares / count;
    if (bn.options.track_running_stats()) {
      bn.num_batches_tracked += 1;
      const double factor =
          bn.options.momentum() ? *bn.options.momentum() : 1.0 / bn.num_batches_tracked.item<double>();
      const torch::Tensor unbiased = variance * (count / std::max(count - 1, 1.0));
      bn.running_mean.mul_(1 - factor).add_(mean.to(bn.running_mean.scalar_type()), factor);
      bn.running_var.mul_(1 - factor).add_(unbiased.to(bn.running_var.scalar_type()), factor);
    }
  }
  const torch::Tensor inverse_std = (variance + bn.options.eps()).rsqrt();
  return SynchronisedBatchNormFunction::apply(x, bn.weight, bn.bias, mean, inverse_std, count, &group);
}

}  // namespace

TrainConfig AgreeOnConfig(TrainingGroup& group, const TrainConfig& own, const nlohmann::json& given) {
  const nlohmann::json root =
      nlohmann::json::parse(group.ShareFromRoot("config", group.is_root() ? ToJson(own).dump() : std::string()));
  nlohmann::json merged = root;
  std::string differing;
  if (!group.is_root()) {
    for (const auto& [key, value] : given.items()) {
      if (MachineLocalKeys().count(key) != 0) {
        merged[key] = value;
      } else if (!root.contains(key) || root.at(key) != value) {
        differing += "\n  " + key + ": " + value.dump() + " here, " +
                     (root.contains(key) ? root.at(key).dump() : "none") + " on rank 0";
      }
    }
  }
  // Every rank reports its verdict, so that rank 0 stops at once instead of waiting for a rank
  // that gave up.
  const std::vector<std::string> verdicts = group.GatherAtRoot("config-verdict", differing);
  for (size_t r = 0; r < verdicts.size(); ++r) {
    if (!verdicts[r].empty()) {
      throw std::invalid_argument(group.Name() + ": rank " + std::to_string(r) +
                                  " was given settings that differ from rank 0's:" + verdicts[r]);
    }
  }
  if (!differing.empty()) {
    throw std::invalid_argument(group.Name() +
                                ": settings differ from rank 0's (the group trains with rank 0's; only data, threads, "
                                "workers and device may differ per process):" +
                                differing);
  }
  if (group.is_root()) return own;
  return ApplyJson(TrainConfig{}, merged, "rank 0's configuration");
}

void UseSynchronisedBatchNorm(torch::nn::Module& module, TrainingGroup& group) {
  for (const std::shared_ptr<torch::nn::Module>& m : module.modules(/*include_self=*/true)) {
    if (auto* conv = m->as<model::ConvBnReluImpl>()) {
      conv->training_batch_norm = [&group](torch::nn::BatchNorm2dImpl& bn, const torch::Tensor& x) {
        return SynchronisedBatchNorm(bn, x, group);
      };
    }
  }
}

void BroadcastFromRoot(TrainingGroup& group, model::PoseNet& model, PoseLoss& loss, torch::optim::Optimizer& optimizer,
                       bool with_optimizer, TrainingState* state) {
  // One libtorch archive, as in a checkpoint, sent as bytes.
  std::string bytes;
  if (group.is_root()) {
    torch::serialize::OutputArchive archive, model_archive, loss_archive, optimizer_archive;
    model->save(model_archive);
    loss->save(loss_archive);
    archive.write("model", model_archive);
    archive.write("loss", loss_archive);
    if (with_optimizer) {
      optimizer.save(optimizer_archive);
      archive.write("optimizer", optimizer_archive);
      archive.write("state", torch::tensor({state->epoch, state->step_in_epoch, state->global_step}));
    }
    archive.save_to([&bytes](const void* data, size_t size) {
      bytes.append(static_cast<const char*>(data), size);
      return size;
    });
  }
  group.BroadcastBytes(&bytes);
  if (group.is_root()) return;

  const torch::Device device = model->parameters().front().device();
  torch::serialize::InputArchive archive, model_archive, loss_archive, optimizer_archive;
  archive.load_from(bytes.data(), bytes.size(), device);
  archive.read("model", model_archive);
  archive.read("loss", loss_archive);
  model->load(model_archive);
  loss->load(loss_archive);
  if (with_optimizer) {
    archive.read("optimizer", optimizer_archive);
    optimizer.load(optimizer_archive);
    torch::Tensor position;
    archive.read("state", position);
    position = position.cpu();
    state->epoch = position[0].item<int64_t>();
    state->step_in_epoch = position[1].item<int64_t>();
    state->global_step = position[2].item<int64_t>();
  }
}

double SumGradients(TrainingGroup& group, const std::vector<torch::Tensor>& parameters, double part_loss) {
  // One flat buffer: every gradient (zeros where this rank has none), then per parameter a 1
  // where this rank has a gradient, then the part's loss.
  TORCH_CHECK(!parameters.empty(), "SumGradients: no parameters");
  const torch::TensorOptions options = parameters.front().options().requires_grad(false);
  std::vector<torch::Tensor> pieces;
  torch::Tensor tail = torch::zeros({static_cast<int64_t>(parameters.size()) + 1}, torch::kFloat);
  float* tail_values = tail.data_ptr<float>();
  for (size_t i = 0; i < parameters.size(); ++i) {
    const torch::Tensor& p = parameters[i];
    TORCH_CHECK(p.scalar_type() == options.dtype(), "SumGradients: parameters of mixed types");
    const bool has = p.grad().defined();
    pieces.push_back(has ? p.grad().reshape({-1}) : torch::zeros({p.numel()}, options));
    tail_values[i] = has ? 1.0f : 0.0f;
  }
  tail_values[parameters.size()] = static_cast<float>(part_loss);
  pieces.push_back(tail.to(options));
  torch::Tensor buffer = torch::cat(pieces);
  group.SumInPlace(buffer);

  const torch::Tensor summed_tail = buffer.slice(0, buffer.numel() - tail.numel()).cpu().contiguous();
  const float* summed = summed_tail.data_ptr<float>();
  int64_t offset = 0;
  for (size_t i = 0; i < parameters.size(); ++i) {
    torch::Tensor p = parameters[i];
    const torch::Tensor sum = buffer.slice(0, offset, offset + p.numel()).view_as(p);
    offset += p.numel();
    if (summed[i] == 0) continue;  // no rank has one
    if (p.grad().defined()) {
      p.mutable_grad().copy_(sum);
    } else {
      p.mutable_grad() = sum.clone();
    }
  }
  return summed[parameters.size()];
}

std::vector<eval::FrameError> GatherFrameErrors(TrainingGroup& group, const std::vector<eval::FrameError>& errors) {
  // Padded to the longest list, so that every rank sends the same shape.
  const std::vector<torch::Tensor> counts = group.AllGather(torch::tensor({static_cast<int64_t>(errors.size())}));
  int64_t longest = 0;
  for (const torch::Tensor& count : counts) longest = std::max(longest, count.item<int64_t>());
  std::vector<eval::FrameError> all;
  if (longest == 0) return all;
  torch::Tensor local = torch::zeros({longest, 2}, torch::kDouble);
  double* local_values = local.data_ptr<double>();
  for (size_t i = 0; i < errors.size(); ++i) {
    local_values[2 * i] = errors[i].position_m;
    local_values[2 * i + 1] = errors[i].orientation_deg;
  }
  const std::vector<torch::Tensor> gathered = group.AllGather(local);
  for (size_t r = 0; r < gathered.size(); ++r) {
    const torch::Tensor rows = gathered[r].cpu().contiguous();
    const double* values = rows.data_ptr<double>();
    for (int64_t i = 0; i < counts[r].item<int64_t>(); ++i) all.push_back({values[2 * i], values[2 * i + 1]});
  }
  return all;
}

uint64_t DropoutSeed(uint64_t seed, int64_t global_step, int rank) {
  // std::seed_seq's mixing is specified by the standard: the same seeds with every library.
  const uint64_t step = static_cast<uint64_t>(global_step);
  std::seed_seq mix{static_cast<uint32_t>(seed), static_cast<uint32_t>(seed >> 32), static_cast<uint32_t>(step),
                    static_cast<uint32_t>(step >> 32), static_cast<uint32_t>(rank)};
  uint32_t words[2];
  mix.generate(words, words + 2);
  return (static_cast<uint64_t>(words[1]) << 32) | words[0];
}

}  // namespace kestrel::train
