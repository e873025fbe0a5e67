#include "trainer/train/predictor.h"

#include <algorithm>
#include <optional>

#include "trainer/data/batch_loader.h"
#include "trainer/train/training_group.h"
#include "trainer/util/progress.h"

namespace kestrel::train {
namespace {

// Row-major [n, 3] and [n, 4] CPU tensors to poses.
std::vector<geometry::CameraPose> ToCameraPoses(const torch::Tensor& positions, const torch::Tensor& orientations) {
  const torch::Tensor p = positions.to(torch::kCPU, torch::kFloat).contiguous();
  const torch::Tensor q = orientations.to(torch::kCPU, torch::kFloat).contiguous();
  std::vector<geometry::CameraPose> poses(p.size(0));
  for (int64_t i = 0; i < p.size(0); ++i) poses[i] = ToCameraPose(p[i].data_ptr<float>(), q[i].data_ptr<float>());
  return poses;
}

}  // namespace

geometry::CameraPose ToCameraPose(const float* position, const float* orientation) {
  geometry::CameraPose pose;
  pose.position = Eigen::Vector3d(position[0], position[1], position[2]);
  pose.orientation =
      geometry::CanonicalQuaternion(Eigen::Quaterniond(orientation[0], orientation[1], orientation[2], orientation[3]));
  return pose;
}

std::vector<geometry::CameraPose> PredictPoses(model::PoseNet& model, const data::Dataset& dataset,
                                               const TrainConfig& config, const torch::Device& device,
                                               const std::string& progress_label, TrainingGroup* group) {
  torch::NoGradGuard no_grad;
  const bool was_training = model->is_training();
  model->eval();

  data::LoaderOptions options;
  options.batch_size = config.batch_size;
  options.shuffle = false;
  options.seed = config.seed;
  options.workers = config.workers;
  options.augment_rotation_deg = 0;
  options.random_crop = false;
  options.input = config.input;
  std::vector<data::Window> windows = data::MakeSequences(dataset, 1, 1);
  if (group != nullptr) {
    std::vector<data::Window> mine;
    for (size_t i = size_t(group->rank()); i < windows.size(); i += size_t(group->world_size())) {
      mine.push_back(windows[i]);
    }
    windows = std::move(mine);
  }

  const int64_t frames = static_cast<int64_t>(dataset.frames.size());
  torch::Tensor features = torch::zeros({frames, model->backbone->feature_channels()});
  std::unique_ptr<util::Progress> progress;
  if (!progress_label.empty()) {
    progress = std::make_unique<util::Progress>(progress_label, static_cast<int64_t>(windows.size()), "frames");
  }
  std::optional<data::BatchLoader> loader;
  if (!windows.empty()) {  // a rank of a group larger than the dataset may have no frame
    loader.emplace(dataset, std::move(windows), options);
    loader->StartEpoch(0);
  }
  data::Batch batch;
  int64_t done = 0;
  while (loader && loader->Next(&batch)) {
    const torch::Tensor images =
        torch::from_blob(batch.images.data(), {batch.batch, 1, batch.height, batch.width, batch.channels}, torch::kChar)
            .to(device);
    const torch::Tensor batch_features = model->backbone->forward(model->Dequantize(images)).features.cpu();
    std::vector<int64_t> rows;
    for (const data::FrameRef& frame : batch.frames) rows.push_back(static_cast<int64_t>(frame.frame_index));
    features.index_copy_(0, torch::tensor(rows), batch_features);
    done += batch.batch;
    if (progress) progress->Update(done);
  }
  if (progress) progress->Finish();
  if (group != nullptr) group->SumInPlace(features);

  std::vector<geometry::CameraPose> poses;
  if (model->options.head() == model::HeadKind::kFc) {
    const model::PosePrediction p = model->Head(features.unsqueeze(1).to(device));
    poses = ToCameraPoses(p.position.select(1, 0), p.orientation.select(1, 0));
  } else {
    poses.resize(frames);
    for (int64_t begin = 0; begin < frames;) {
      int64_t end = begin + 1;
      while (end < frames && data::InOneSequence(dataset.frames[end], dataset.frames[begin])) ++end;
      const int64_t length = std::min<int64_t>(config.sequence_length, end - begin);
      // [n, C] -> windows [n - L + 1, L, C]
      const torch::Tensor windows = features.slice(0, begin, end).unfold(0, length, 1).permute({0, 2, 1});
      const model::PosePrediction p = model->Head(windows.contiguous().to(device));
      const std::vector<geometry::CameraPose> first = ToCameraPoses(p.position[0], p.orientation[0]);
      const std::vector<geometry::CameraPose> last =
          ToCameraPoses(p.position.select(1, length - 1), p.orientation.select(1, length - 1));
      for (int64_t t = begin; t < end; ++t) {
        const int64_t local = t - begin;
        poses[t] = local < length - 1 ? first[local] : last[local - (length - 1)];
      }
      begin = end;
    }
  }
  model->train(was_training);
  return poses;
}

}  // namespace kestrel::train
