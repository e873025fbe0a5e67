#include "trainer/export/compare.h"

#include <torch/torch.h>

#include <algorithm>
#include <cstdio>
#include <map>
#include <optional>
#include <stdexcept>

#include <opencv2/imgcodecs.hpp>

#include "trainer/data/batch_loader.h"
#include "trainer/data/bgr_frame.h"
#include "trainer/export/trained_run.h"
#include "trainer/geometry/pose.h"
#include "trainer/integer_reference/integer_reference.h"
#include "trainer/integer_reference/recording_session.h"
#include "trainer/model_file/model_file.h"
#include "trainer/train/predictor.h"
#include "trainer/util/progress.h"

namespace kestrel::exporter {
namespace {

double Median(std::vector<double> values) {
  if (values.empty()) return 0;
  std::sort(values.begin(), values.end());
  const size_t n = values.size();
  return n % 2 == 1 ? values[n / 2] : 0.5 * (values[n / 2 - 1] + values[n / 2]);
}

std::string Metadata(const fb::Model& model, const std::string& key) {
  if (model.metadata() == nullptr) return "";
  for (const fb::KeyValue* kv : *model.metadata()) {
    if (kv->key() && kv->key()->str() == key) return kv->value() ? kv->value()->str() : "";
  }
  return "";
}

// The runtime's raw pose (Q15.16 metres, Q1.30 quaternion) as a CameraPose.
geometry::CameraPose PoseFromRaw(const std::array<int32_t, 7>& raw) {
  float position[3], orientation[4];
  for (int i = 0; i < 3; ++i) position[i] = static_cast<float>(raw[i] / 65536.0);
  for (int i = 0; i < 4; ++i) orientation[i] = static_cast<float>(raw[3 + i] / 1073741824.0);
  return train::ToCameraPose(position, orientation);
}

}  // namespace

CompareReport Compare(const CompareOptions& options) {
  const model_file::AlignedBytes file = model_file::ReadFileAligned(options.model_file.string());
  const std::vector<uint8_t> bytes(file.data(), file.data() + file.size());
  integer_reference::RecordingSession runtime(bytes, HeadMode::kSlidingWindow, 0, options.kernels,
                                              options.kernel_workers);
  integer_reference::IntegerReference reference(bytes, HeadMode::kSlidingWindow, 0);
  const fb::Model& model = runtime.model().fb();

  std::filesystem::path run_dir = options.checkpoint;
  if (run_dir.empty()) run_dir = Metadata(model, "checkpoint");
  if (run_dir.empty()) {
    throw std::runtime_error("compare: " + options.model_file.string() +
                             " names no checkpoint in its metadata; pass --checkpoint RUN_DIR");
  }
  // The file the model was exported from; models from before best.pt were exported from
  // checkpoint.pt.
  const std::string exported_from = Metadata(model, "checkpoint_file");
  const std::filesystem::path checkpoint = run_dir / (exported_from.empty() ? "checkpoint.pt" : exported_from);
  if (!std::filesystem::exists(checkpoint)) {
    throw std::runtime_error("compare: " + checkpoint.string() + " (the checkpoint " + options.model_file.string() +
                             " was exported from) does not exist");
  }
  FloatNetwork network = LoadFloatNetwork(checkpoint, options.threads);
  const train::TrainConfig& config = network.config;
  if (config.sequence_length != model.sequence_length()) {
    throw std::runtime_error("compare: the checkpoint's sequence length " + std::to_string(config.sequence_length) +
                             " differs from the model's " + std::to_string(model.sequence_length()) +
                             " (is this the run the model was exported from?)");
  }

  data::LoadOptions load;
  load.skip_bad = options.skip_bad;
  data::Dataset dataset = data::LoadDataset(options.data, options.split, config.format, load);
  const std::string skipped = data::SkippedReport(dataset);
  if (!skipped.empty()) std::fprintf(stderr, "%s\n", skipped.c_str());
  if (options.frames > 0 && dataset.frames.size() > size_t(options.frames))
    dataset.frames.resize(size_t(options.frames));
  if (dataset.frames.empty()) throw std::runtime_error("compare: no frames in " + options.data.string());

  // The float network on the same frames (the predictor windows them as training did).
  const std::vector<geometry::CameraPose> float_poses =
      train::PredictPoses(network.net, dataset, config, torch::kCPU, options.progress ? "float" : "");

  // Runtime and integer reference, frame by frame: the runtime preprocesses each camera frame
  // through the model file's own InputSpec, as onboard; the reference gets the trainer's
  // preprocessing (the checkpoint's input configuration), so a model whose input transform is
  // not the training one differs from its input tensor on.
  data::BatchLoader loader(dataset, data::MakeSequences(dataset, 1, 1), EvaluationLoader(config, 1));
  std::optional<util::Progress> progress;
  if (options.progress) progress.emplace("compare", int64_t(dataset.frames.size()), "frames");

  CompareReport report;
  report.kernels = runtime.kernel_table().name;
  report.kernel_threads = options.kernel_workers != nullptr ? options.kernel_workers->thread_count() : 1;
  std::map<int, LayerAccuracy> layers;
  std::vector<geometry::CameraPose> int_poses;
  std::vector<double> position_diffs, orientation_diffs;
  const data::FrameRecord* previous = nullptr;
  data::Batch batch;
  while (loader.Next(&batch)) {
    const data::FrameRecord& frame = dataset.frames[batch.frames[0].frame_index];
    if (previous == nullptr || !data::InOneSequence(*previous, frame)) {
      runtime.Reset();
      reference.Reset();
    }
    previous = &frame;
    const cv::Mat camera = cv::imread(frame.image.string(), cv::IMREAD_COLOR);
    if (camera.empty()) throw std::runtime_error("compare: " + frame.image.string() + " does not decode");
    const std::array<int32_t, 7> raw = runtime.PushFrame(data::BgrFrame(camera));
    reference.Push(batch.images);
    for (const auto& [index, values] : runtime.tensors()) {
      const std::vector<int64_t>& expected = reference.tensor(index);
      LayerAccuracy& layer = layers[index];
      layer.tensor = index;
      const fb::Tensor& t = *model.tensors()->Get(uint32_t(index));
      layer.name = t.name() ? t.name()->str() : std::to_string(index);
      if (index == model.input_tensor()) layer.name += " (the model's InputSpec vs the training input)";
      if (expected.size() != values.size()) {
        throw std::runtime_error("compare: tensor '" + layer.name + "' has " + std::to_string(values.size()) +
                                 " values in the runtime, " + std::to_string(expected.size()) + " in the reference");
      }
      for (size_t i = 0; i < values.size(); ++i) {
        const int64_t diff = values[i] > expected[i] ? values[i] - expected[i] : expected[i] - values[i];
        layer.values += 1;
        if (diff != 0) ++layer.mismatched_values;
        layer.max_abs_diff_lsb = std::max(layer.max_abs_diff_lsb, diff);
      }
    }
    const geometry::CameraPose int_pose = PoseFromRaw(raw);
    const geometry::CameraPose& float_pose = float_poses[int_poses.size()];
    position_diffs.push_back(geometry::PositionError(int_pose, float_pose));
    orientation_diffs.push_back(geometry::OrientationErrorDeg(int_pose.orientation, float_pose.orientation));
    int_poses.push_back(int_pose);
    report.int_raw.push_back(raw);
    if (progress) progress->Update(int64_t(int_poses.size()));
  }
  if (progress) progress->Finish();

  report.frames = static_cast<int>(int_poses.size());
  report.skipped_items = dataset.skipped.size();
  for (auto& [index, layer] : layers) {
    report.compared_values += layer.values;
    report.mismatched_values += layer.mismatched_values;
    report.max_abs_diff_lsb = std::max(report.max_abs_diff_lsb, layer.max_abs_diff_lsb);
    report.layers.push_back(layer);
  }
  report.float_vs_int_position_m_median = Median(position_diffs);
  report.float_vs_int_orientation_deg_median = Median(orientation_diffs);
  report.float_vs_int_position_m_max = *std::max_element(position_diffs.begin(), position_diffs.end());
  report.float_vs_int_orientation_deg_max = *std::max_element(orientation_diffs.begin(), orientation_diffs.end());
  report.truth = eval::Poses(dataset);
  report.float_errors = eval::Summarize(eval::ComputeFrameErrors(report.truth, float_poses));
  report.int_errors = eval::Summarize(eval::ComputeFrameErrors(report.truth, int_poses));
  report.float_poses = float_poses;
  report.int_poses = std::move(int_poses);
  return report;
}

nlohmann::json ToJson(const CompareReport& r) {
  nlohmann::json j;
  j["frames"] = r.frames;
  j["skipped_items"] = r.skipped_items;
  j["kernels"] = r.kernels;
  j["kernel_threads"] = r.kernel_threads;
  j["compared_values"] = r.compared_values;
  j["mismatched_values"] = r.mismatched_values;
  j["max_abs_diff_lsb"] = r.max_abs_diff_lsb;
  for (const LayerAccuracy& layer : r.layers) {
    j["layers"].push_back({{"name", layer.name},
                           {"tensor", layer.tensor},
                           {"values", layer.values},
                           {"mismatched_values", layer.mismatched_values},
                           {"max_abs_diff_lsb", layer.max_abs_diff_lsb}});
  }
  j["float_vs_int_position_m_median"] = r.float_vs_int_position_m_median;
  j["float_vs_int_position_m_max"] = r.float_vs_int_position_m_max;
  j["float_vs_int_orientation_deg_median"] = r.float_vs_int_orientation_deg_median;
  j["float_vs_int_orientation_deg_max"] = r.float_vs_int_orientation_deg_max;
  j["float_median_position_m"] = r.float_errors.median_position_m;
  j["int_median_position_m"] = r.int_errors.median_position_m;
  j["float_median_orientation_deg"] = r.float_errors.median_orientation_deg;
  j["int_median_orientation_deg"] = r.int_errors.median_orientation_deg;
  auto ratio = [](double a, double b) { return b > 0 ? a / b : 0.0; };
  j["int_over_float_position"] = ratio(r.int_errors.median_position_m, r.float_errors.median_position_m);
  j["int_over_float_orientation"] = ratio(r.int_errors.median_orientation_deg, r.float_errors.median_orientation_deg);
  j["float_errors"] = eval::ToJson(r.float_errors);
  j["int_errors"] = eval::ToJson(r.int_errors);
  j["int_poses"] = nlohmann::json::array();
  for (size_t i = 0; i < r.int_poses.size(); ++i) {
    const geometry::CameraPose& pose = r.int_poses[i];
    const Eigen::Quaterniond& q = pose.orientation;
    j["int_poses"].push_back({{"position", {pose.position.x(), pose.position.y(), pose.position.z()}},
                              {"orientation", {q.w(), q.x(), q.y(), q.z()}},
                              {"raw", r.int_raw[i]}});
  }
  return j;
}

}  // namespace kestrel::exporter
