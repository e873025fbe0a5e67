#include "trainer/export/exporter.h"

#include <torch/torch.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <map>
#include <opencv2/imgcodecs.hpp>
#include <optional>
#include <stdexcept>

#include "kestrel/output_shapes.h"
#include "kestrel/session.h"
#include "trainer/data/batch_loader.h"
#include "trainer/data/dataset.h"
#include "trainer/export/trained_run.h"
#include "trainer/integer_reference/golden.h"
#include "trainer/model/posenet.h"
#include "trainer/model_file/input_spec.h"
#include "trainer/model_file/model_builder.h"
#include "trainer/model_file/model_file.h"
#include "trainer/util/progress.h"

namespace kestrel::exporter {
namespace {

using model::ConvBnReluImpl;
using model::InceptionImpl;
using model::StageSpecKind;

// Fixed formats of the head (exporter.h).
constexpr float kHiddenScale = 1.0f / 127.0f;        // LSTM h = o * tanh(c) lies in (-1, 1)
const float kPositionScale = std::ldexp(1.0f, -16);  // regressor outputs, int32
const float kOrientationScale = std::ldexp(1.0f, -20);
constexpr int kMaxCellIntegerBits = 6;
constexpr int64_t kAccumulatorLimit = int64_t{1} << 31;

// ---------------------------------------------------------------------------------------------
// Calibration: the float network run stage by stage, every quantization point observed.

class Calibrator {
 public:
  Calibrator(model::PoseNet& net, const ExportOptions& options) : net_(net), options_(options) {}

  void Observe(const std::string& name, const torch::Tensor& t) {
    const torch::Tensor c = t.detach().to(torch::kCPU, torch::kFloat).contiguous();
    auto [it, inserted] = observers_.try_emplace(name, observers_.size() + 1);
    it->second.Observe(c.data_ptr<float>(), static_cast<size_t>(c.numel()));
  }

  // One batch of windows [B, L, H, W, C] int8.
  void Run(const torch::Tensor& frames) {
    torch::NoGradGuard no_grad;
    const int64_t batch = frames.size(0), length = frames.size(1);
    torch::Tensor x = net_->Dequantize(frames);
    for (const auto& stage : net_->backbone->stages()) {
      switch (stage.spec.kind) {
        case StageSpecKind::kConv:
          x = stage.module.ptr()->as<ConvBnReluImpl>()->forward(x);
          Observe(stage.spec.conv.name, x);
          break;
        case StageSpecKind::kMaxPool:
          x = stage.module.ptr()->as<torch::nn::MaxPool2dImpl>()->forward(x);
          break;
        case StageSpecKind::kInception: {
          auto* block = stage.module.ptr()->as<InceptionImpl>();
          const std::string& n = stage.spec.inception.name;
          const torch::Tensor b2_reduce = block->branch2->ptr<ConvBnReluImpl>(0)->forward(x);
          const torch::Tensor b3_reduce = block->branch3->ptr<ConvBnReluImpl>(0)->forward(x);
          Observe(n + ".branch2.0", b2_reduce);
          Observe(n + ".branch3.0", b3_reduce);
          x = torch::cat({block->branch1->forward(x), block->branch2->ptr<ConvBnReluImpl>(1)->forward(b2_reduce),
                          block->branch3->ptr<ConvBnReluImpl>(1)->forward(b3_reduce), block->branch4->forward(x)},
                         1);
          Observe(n, x);
          break;
        }
      }
    }
    const torch::Tensor features = torch::adaptive_avg_pool2d(x, {1, 1}).flatten(1);
    if (net_->options.head() == model::HeadKind::kFc) {
      Observe("fc_head.fc", torch::relu(net_->fc_head->fc->forward(features)));
      return;
    }
    const torch::Tensor steps = features.view({batch, length, -1});
    torch::optional<std::tuple<torch::Tensor, torch::Tensor>> position_state, orientation_state;
    for (int64_t t = 0; t < length; ++t) {
      position_state = net_->lstm_head->position_cell->forward(steps.select(1, t), position_state);
      orientation_state = net_->lstm_head->orientation_cell->forward(steps.select(1, t), orientation_state);
      Observe("lstm_head.position_cell.c", std::get<1>(*position_state));
      Observe("lstm_head.orientation_cell.c", std::get<1>(*orientation_state));
    }
  }

  const RangeObserver& observer(const std::string& name) const {
    const auto it = observers_.find(name);
    if (it == observers_.end()) throw std::logic_error("export: no calibration data for '" + name + "'");
    return it->second;
  }

  ActivationQuantization Quantize(const std::string& name, std::vector<QuantizationPoint>* report) const {
    const RangeObserver& o = observer(name);
    const Range range = ChooseRange(o, options_.calibration, options_.percentile);
    const ActivationQuantization q = QuantizeRange(range);
    report->push_back({name, o.min(), o.max(), range.lo, range.hi, q.scale, q.zero_point});
    return q;
  }

 private:
  model::PoseNet& net_;
  const ExportOptions& options_;
  std::map<std::string, RangeObserver> observers_;
};

// ---------------------------------------------------------------------------------------------
// Weights.

struct RealLayer {
  std::vector<int32_t> shape;  // OHWI for convolutions, [rows, columns] for FC / LSTM
  std::vector<float> weights;  // in that layout
  std::vector<float> bias;     // one per output row
};

std::vector<float> ToVector(const torch::Tensor& t) {
  const torch::Tensor c = t.detach().to(torch::kCPU, torch::kFloat).contiguous();
  return {c.data_ptr<float>(), c.data_ptr<float>() + c.numel()};
}

// conv (no bias) then BatchNorm in eval mode, y = gamma (x - mean) / sqrt(var + eps) + beta,
// is one conv with w' = w * gamma / sqrt(var + eps) and b' = beta - gamma * mean / sqrt(var + eps).
RealLayer FoldConvBn(ConvBnReluImpl& m) {
  torch::NoGradGuard no_grad;
  const torch::Tensor w = m.conv->weight.detach().to(torch::kCPU, torch::kFloat);
  const auto& bn = *m.bn;
  const torch::Tensor inv_std = torch::rsqrt(bn.running_var.detach().to(torch::kCPU, torch::kFloat) + bn.options.eps());
  const torch::Tensor gamma = bn.weight.detach().to(torch::kCPU, torch::kFloat);
  const torch::Tensor factor = gamma * inv_std;
  const torch::Tensor folded = (w * factor.view({-1, 1, 1, 1})).permute({0, 2, 3, 1});  // OIHW -> OHWI
  const torch::Tensor bias = bn.bias.detach().to(torch::kCPU, torch::kFloat) -
                             bn.running_mean.detach().to(torch::kCPU, torch::kFloat) * factor;
  RealLayer layer;
  for (int64_t d : folded.sizes()) layer.shape.push_back(static_cast<int32_t>(d));
  layer.weights = ToVector(folded);
  layer.bias = ToVector(bias);
  return layer;
}

RealLayer LinearLayer(const torch::Tensor& weight, const torch::Tensor& bias) {
  RealLayer layer;
  layer.shape = {static_cast<int32_t>(weight.size(0)), static_cast<int32_t>(weight.size(1))};
  layer.weights = ToVector(weight);
  layer.bias = ToVector(bias);
  return layer;
}

// ---------------------------------------------------------------------------------------------
// The integer graph: the float network's layers quantized into a Kestrel model (ModelBuilder).

class QuantizedModelWriter {
 public:
  QuantizedModelWriter(const Calibrator& calibration, ExportReport* report,
                       const model_file::ModelBuilderOptions& builder_options)
      : calibration_(calibration), report_(report), builder_(builder_options) {}

  model_file::ModelBuilder& builder() { return builder_; }

  ActivationQuantization Quantization(const std::string& name) { return calibration_.Quantize(name, &report_->points); }

  // Symmetric per-row int8 weights: scale[row] = max |w[row]| / 127.
  int AddWeights(const std::string& name, const RealLayer& layer) {
    const int rows = layer.shape.front();
    const size_t row_size = layer.weights.size() / size_t(rows);
    std::vector<int8_t> q(layer.weights.size());
    std::vector<float> scales(static_cast<size_t>(rows));
    for (int r = 0; r < rows; ++r) {
      float largest = 0;
      for (size_t i = 0; i < row_size; ++i) largest = std::max(largest, std::abs(layer.weights[r * row_size + i]));
      scales[size_t(r)] = largest > 0 ? largest / 127.0f : 1.0f;  // an all-zero row: any scale
      for (size_t i = 0; i < row_size; ++i) {
        const float v = std::round(layer.weights[r * row_size + i] / scales[size_t(r)]);
        q[r * row_size + i] = static_cast<int8_t>(std::clamp(v, -127.0f, 127.0f));
      }
    }
    return builder_.AddWeights(name + ".weight", layer.shape, q, scales);
  }

  // int32 biases at input_scale * weight_scale[row], kept inside the verifier's accumulator
  // bound (a clamp would be reported: it never happens with trained weights).
  int AddBias(const std::string& name, const RealLayer& layer, int input, int weights) {
    const std::vector<float>& scales = builder_.tensor(weights).quantization->scale;
    const int64_t row_size = int64_t(layer.weights.size()) / layer.shape.front();
    const double limit = double(kAccumulatorLimit - 1 - row_size * 255 * 128);
    const double input_scale = builder_.scale(input);
    std::vector<int32_t> bias(layer.bias.size());
    for (size_t r = 0; r < bias.size(); ++r) {
      const double v = std::round(layer.bias[r] / (input_scale * scales[r]));
      if (std::abs(v) > limit) ++report_->clamped_biases;
      bias[r] = static_cast<int32_t>(std::clamp(v, -limit, limit));
    }
    return builder_.AddBias(name + ".bias", bias, input, weights);
  }

  std::pair<int, int> AddLayerWeights(const std::string& name, const RealLayer& layer, int input) {
    const int weights = AddWeights(name, layer);
    return {weights, AddBias(name, layer, input, weights)};
  }

  int Conv(const std::string& name, ConvBnReluImpl& module, int input, const ActivationQuantization& q) {
    const RealLayer layer = FoldConvBn(module);
    const auto [weights, bias] = AddLayerWeights(name, layer, input);
    const auto& in_shape = builder_.tensor(input).shape;
    const int kernel = layer.shape[1];
    const int stride = module.spec.stride;
    const int pad = module.spec.padding;
    const int out_h = static_cast<int>(ConvOutputSize(in_shape[1], kernel, stride, pad, pad));
    const int out_w = static_cast<int>(ConvOutputSize(in_shape[2], kernel, stride, pad, pad));
    const int output =
        builder_.AddActivation(name, fb::ElementType::INT8, {1, out_h, out_w, layer.shape[0]}, q.scale, q.zero_point);
    builder_.AddConv2D(Stage::kBackbone, name, input, weights, bias, output,
                       model_file::WindowGeometry::Square(stride, pad), true);
    return output;
  }

  int MaxPool(const std::string& name, int input, int kernel, int stride, int pad, bool ceil_mode) {
    const auto& s = builder_.tensor(input).shape;
    const int out_h = static_cast<int>(PoolOutputSize(s[1], kernel, stride, pad, pad, ceil_mode));
    const int out_w = static_cast<int>(PoolOutputSize(s[2], kernel, stride, pad, pad, ceil_mode));
    const int output = builder_.AddActivation(name, fb::ElementType::INT8, {1, out_h, out_w, s[3]},
                                              builder_.scale(input), builder_.zero_point(input));
    builder_.AddPool2D(Stage::kBackbone, name, fb::PoolKind::MAXIMUM, input, output, kernel, kernel,
                       model_file::WindowGeometry::Square(stride, pad), ceil_mode);
    return output;
  }

  int Inception(const std::string& n, InceptionImpl& block, int input) {
    const ActivationQuantization out_q = Quantization(n);
    const int b1 = Conv(n + ".branch1", *block.branch1, input, out_q);
    const int b2r =
        Conv(n + ".branch2.0", *block.branch2->ptr<ConvBnReluImpl>(0), input, Quantization(n + ".branch2.0"));
    const int b2 = Conv(n + ".branch2.1", *block.branch2->ptr<ConvBnReluImpl>(1), b2r, out_q);
    const int b3r =
        Conv(n + ".branch3.0", *block.branch3->ptr<ConvBnReluImpl>(0), input, Quantization(n + ".branch3.0"));
    const int b3 = Conv(n + ".branch3.1", *block.branch3->ptr<ConvBnReluImpl>(1), b3r, out_q);
    const int b4p = MaxPool(n + ".branch4.0", input, 3, 1, 1, true);
    const int b4 = Conv(n + ".branch4.1", *block.branch4->ptr<ConvBnReluImpl>(1), b4p, out_q);
    const auto& s = builder_.tensor(b1).shape;
    int channels = 0;
    for (int branch : {b1, b2, b3, b4}) channels += builder_.tensor(branch).shape[3];
    const int output =
        builder_.AddActivation(n, fb::ElementType::INT8, {1, s[1], s[2], channels}, out_q.scale, out_q.zero_point);
    builder_.AddConcat(Stage::kBackbone, n, {b1, b2, b3, b4}, output);
    return output;
  }

  int GlobalAveragePool(int input) {
    const auto& s = builder_.tensor(input).shape;
    const int output = builder_.AddActivation("avgpool", fb::ElementType::INT8, {1, 1, 1, s[3]}, builder_.scale(input),
                                              builder_.zero_point(input));
    builder_.AddPool2D(Stage::kBackbone, "avgpool", fb::PoolKind::AVERAGE, input, output, s[1], s[2],
                       model_file::WindowGeometry(), false);
    return output;
  }

  int FullyConnected(Stage stage, const std::string& name, const RealLayer& layer, int input, fb::ElementType type,
                     float scale, int32_t zero_point, bool relu) {
    const auto [weights, bias] = AddLayerWeights(name, layer, input);
    const int output = builder_.AddActivation(name, type, {1, layer.shape[0]}, scale, zero_point);
    builder_.AddFullyConnected(stage, name, input, weights, bias, output, relu);
    return output;
  }

  // One torch::nn::LSTMCell (gate rows i, f, g, o, as the runtime): returns h.
  int LstmCell(const std::string& name, torch::nn::LSTMCellImpl& cell, int x) {
    const RealLayer input_part = LinearLayer(cell.weight_ih, cell.bias_ih + cell.bias_hh);
    const auto [input_weights, bias] = AddLayerWeights(name + ".input", input_part, x);
    const int units = static_cast<int>(cell.options.hidden_size());
    const int h_state = builder_.AddState(name + ".h_state", fb::ElementType::INT8, {1, units}, kHiddenScale, 0);
    const int recurrent_weights = AddWeights(name + ".recurrent", LinearLayer(cell.weight_hh, cell.bias_hh));
    // Cell state at 2^-(15 - B): the smallest B whose range covers what calibration saw.
    const RangeObserver& c = calibration_.observer(name + ".c");
    const float largest = std::max(std::abs(c.min()), std::abs(c.max()));
    int bits = 0;
    while (bits < kMaxCellIntegerBits && std::ldexp(1.0f, bits) <= largest) ++bits;
    report_->points.push_back({name + ".c", c.min(), c.max(), -std::ldexp(1.0f, bits), std::ldexp(1.0f, bits),
                               std::ldexp(1.0f, -(15 - bits)), 0});
    const int c_state =
        builder_.AddState(name + ".c_state", fb::ElementType::INT16, {1, units}, std::ldexp(1.0f, -(15 - bits)), 0);
    const int h = builder_.AddActivation(name + ".h", fb::ElementType::INT8, {1, units}, kHiddenScale, 0);
    builder_.AddLstmCell(Stage::kRecurrent, name, x, input_weights, recurrent_weights, bias, h_state, c_state, h, bits);
    return h;
  }

 private:
  const Calibrator& calibration_;
  ExportReport* report_;
  model_file::ModelBuilder builder_;
};

// The image at `path` decoded as the loader decodes it (8-bit BGR), rows packed.
integer_reference::GoldenCamera DecodeCamera(const std::filesystem::path& path) {
  const cv::Mat bgr = cv::imread(path.string(), cv::IMREAD_COLOR);
  if (bgr.empty()) throw std::runtime_error("export: golden frame " + path.string() + " does not decode");
  integer_reference::GoldenCamera camera;
  camera.width = bgr.cols;
  camera.height = bgr.rows;
  camera.bgr.resize(size_t(bgr.cols) * size_t(bgr.rows) * 3);
  for (int y = 0; y < bgr.rows; ++y) {
    std::memcpy(camera.bgr.data() + size_t(y) * size_t(bgr.cols) * 3, bgr.ptr(y), size_t(bgr.cols) * 3);
  }
  return camera;
}

// Spreads `windows` to at most `wanted` of them over the whole set rather than its first recording.
std::vector<data::Window> Spread(std::vector<data::Window> windows, size_t wanted) {
  if (windows.size() <= wanted) return windows;
  std::vector<data::Window> spread;
  for (size_t i = 0; i < wanted; ++i) spread.push_back(windows[i * windows.size() / wanted]);
  return spread;
}

// The exported model (`bytes`) on up to `frames` held-out windows through the runtime, as onboard:
// a sliding window of the run's sequence length, the pose of each window's last frame against
// its ground truth.
PoseVariances HeldOutVariances(const std::vector<uint8_t>& bytes, const data::Dataset& held_out,
                               const train::TrainConfig& config, int length, int frames, bool show_progress) {
  const std::vector<data::Window> windows = Spread(data::MakeSequences(held_out, length, 1), size_t(frames));
  if (windows.empty()) return PoseVariances();
  const model_file::AlignedBytes aligned(bytes);
  Model model;
  const Status loaded = model.Load(aligned.data(), aligned.size());
  if (!loaded.ok()) throw std::runtime_error(std::string("export: covariance: ") + loaded.message());
  SessionOptions session_options;
  session_options.window_length = length;
  model_file::AlignedBytes scratch(MemoryPlan::BookkeepingBytes(model));
  MemoryReport need;
  Status status = Session::Measure(model, session_options, scratch.data(), scratch.size(), &need);
  model_file::AlignedBytes arena(need.arena_bytes);
  Session session;
  if (status.ok()) status = session.Init(model, session_options, arena.data(), arena.size());
  if (!status.ok()) throw std::runtime_error(std::string("export: covariance: ") + status.message());
  std::vector<geometry::CameraPose> predicted, truth;
  data::BatchLoader loader(held_out, windows, EvaluationLoader(config, std::max(1, 8 / length)));
  std::optional<util::Progress> progress;
  if (show_progress) progress.emplace("covariance", int64_t(windows.size()), "windows");
  data::Batch batch;
  while (loader.Next(&batch)) {
    const size_t frame_bytes = size_t(batch.height) * batch.width * batch.channels;
    for (int b = 0; b < batch.batch; ++b) {
      session.Reset();
      Pose pose;
      for (int t = 0; t < batch.length; ++t) {
        const size_t k = size_t(b) * batch.length + t;
        status = session.PushInput(batch.images.data() + k * frame_bytes, frame_bytes, &pose);
        if (!status.ok()) throw std::runtime_error(std::string("export: covariance: ") + status.message());
      }
      const size_t last = size_t(b) * batch.length + batch.length - 1;
      geometry::CameraPose p, g;
      p.position = Eigen::Vector3d(pose.position[0], pose.position[1], pose.position[2]);
      p.orientation =
          Eigen::Quaterniond(pose.orientation[0], pose.orientation[1], pose.orientation[2], pose.orientation[3])
              .normalized();
      const float* gp = &batch.positions[last * 3];
      const float* gq = &batch.orientations[last * 4];
      g.position = Eigen::Vector3d(gp[0], gp[1], gp[2]);
      g.orientation = Eigen::Quaterniond(gq[0], gq[1], gq[2], gq[3]).normalized();
      predicted.push_back(p);
      truth.push_back(g);
    }
    if (progress) progress->Update(int64_t(predicted.size()));
  }
  return PoseErrorVariances(predicted, truth);
}

// Calibration windows: the run's sequence length, consecutive frames, enough for `frames`.
std::vector<data::Window> CalibrationWindows(const data::Dataset& set, int length, int frames) {
  const size_t wanted = size_t((frames + length - 1) / length);
  return Spread(data::MakeSequences(set, length, length), wanted);
}

// `windows` through the float network, every quantization point observed; returns the frames.
int Calibrate(Calibrator& calibrator, const data::Dataset& set, const std::vector<data::Window>& windows,
              const train::TrainConfig& config, int length, bool show_progress) {
  data::BatchLoader loader(set, windows, EvaluationLoader(config, std::max(1, 8 / length)));
  std::optional<util::Progress> progress;
  if (show_progress) progress.emplace("calibrate", int64_t(windows.size()) * length, "frames");
  data::Batch batch;
  int64_t done = 0;
  while (loader.Next(&batch)) {
    const torch::Tensor frames = torch::from_blob(
        batch.images.data(), {batch.batch, batch.length, batch.height, batch.width, batch.channels}, torch::kChar);
    calibrator.Run(frames);
    done += int64_t(batch.batch) * batch.length;
    if (progress) progress->Update(done);
  }
  return static_cast<int>(done);
}

// The quantized network through `writer`: input, backbone, feature, head and pose output.
void WriteNetwork(QuantizedModelWriter& writer, model::PoseNet& net, const train::TrainConfig& config) {
  model_file::ModelBuilder& b = writer.builder();
  const data::InputConfig& input_config = config.input;
  const int input = b.AddActivation("input", fb::ElementType::INT8,
                                    {1, input_config.height, input_config.width, input_config.Channels()},
                                    input_config.quantization.scale, input_config.quantization.zero_point);
  b.SetInput(model_file::MakeInputSpec(input_config), input);
  int x = input;
  for (const auto& stage : net->backbone->stages()) {
    switch (stage.spec.kind) {
      case StageSpecKind::kConv:
        x = writer.Conv(stage.spec.conv.name, *stage.module.ptr()->as<ConvBnReluImpl>(), x,
                        writer.Quantization(stage.spec.conv.name));
        break;
      case StageSpecKind::kMaxPool:
        x = writer.MaxPool(stage.spec.pool.name, x, stage.spec.pool.kernel, stage.spec.pool.stride,
                           stage.spec.pool.padding, stage.spec.pool.ceil_mode);
        break;
      case StageSpecKind::kInception:
        x = writer.Inception(stage.spec.inception.name, *stage.module.ptr()->as<InceptionImpl>(), x);
        break;
    }
  }
  const int feature = writer.GlobalAveragePool(x);
  b.SetFeatureTensor(feature);

  int position_input = feature, orientation_input = feature;
  torch::nn::Linear fc_position{nullptr}, fc_orientation{nullptr};
  if (config.head == model::HeadKind::kFc) {
    const ActivationQuantization q = writer.Quantization("fc_head.fc");
    const int hidden = writer.FullyConnected(Stage::kReadout, "fc_head.fc",
                                             LinearLayer(net->fc_head->fc->weight, net->fc_head->fc->bias), feature,
                                             fb::ElementType::INT8, q.scale, q.zero_point, true);
    position_input = orientation_input = hidden;
    fc_position = net->fc_head->fc_position;
    fc_orientation = net->fc_head->fc_orientation;
  } else {
    position_input = writer.LstmCell("lstm_head.position_cell", *net->lstm_head->position_cell, feature);
    orientation_input = writer.LstmCell("lstm_head.orientation_cell", *net->lstm_head->orientation_cell, feature);
    fc_position = net->lstm_head->fc_position;
    fc_orientation = net->lstm_head->fc_orientation;
  }
  // The network's position frame (posenet.h) folded into the regressor: offset + scale (W x + b).
  const torch::Tensor frame_scale = net->position_scale.detach().to(torch::kCPU);
  const torch::Tensor frame_offset = net->position_offset.detach().to(torch::kCPU);
  const int position = writer.FullyConnected(
      Stage::kReadout, "fc_position",
      LinearLayer(fc_position->weight * frame_scale, fc_position->bias * frame_scale + frame_offset), position_input,
      fb::ElementType::INT32, kPositionScale, 0, false);
  const int orientation = writer.FullyConnected(Stage::kReadout, "fc_orientation",
                                                LinearLayer(fc_orientation->weight, fc_orientation->bias),
                                                orientation_input, fb::ElementType::INT32, kOrientationScale, 0, false);
  const int pose = b.AddPoseTensor("pose");
  b.AddPoseOutput(Stage::kReadout, "pose", position, orientation, pose);
  b.SetOutputTensor(pose);
  b.SetSequenceLength(std::max(1, config.sequence_length));
}

// Where the model came from and how it was calibrated.
void AddExportMetadata(model_file::ModelBuilder& b, const std::filesystem::path& run_dir,
                       const std::filesystem::path& checkpoint, const train::TrainConfig& config,
                       const ExportOptions& options, const std::filesystem::path& calibration_data,
                       int calibration_frames) {
  b.AddMetadata("generator", "kestrel export");
  b.AddMetadata("project_version", KESTREL_PROJECT_VERSION);
  b.AddMetadata("training_config", train::ToJson(config).dump());
  b.AddMetadata("checkpoint", std::filesystem::absolute(run_dir).string());
  b.AddMetadata("checkpoint_file", checkpoint.filename().string());
  b.AddMetadata("dataset", config.data);
  b.AddMetadata("input_mode", data::ToString(config.input.resize));
  b.AddMetadata("calibration_method", ToString(options.calibration));
  if (options.calibration == CalibrationMethod::kPercentile) {
    b.AddMetadata("calibration_percentile", std::to_string(options.percentile));
  }
  b.AddMetadata("calibration_data", calibration_data.string());
  b.AddMetadata("calibration_frames", std::to_string(calibration_frames));
}

// Golden vectors of the model `bytes` on the first `frames` frames of the calibration data's
// first recording, in order, preprocessed as the trainer does; the first one's camera frame goes
// with it, so that every replay (this one first) checks that the model's own InputSpec gives the
// trainer's input bit for bit. Checked against the runtime before it is returned.
integer_reference::GoldenSet ExportGolden(const std::vector<uint8_t>& bytes, const data::Dataset& calibration_set,
                                          const train::TrainConfig& config, int length, int frames) {
  std::vector<std::vector<int8_t>> inputs;
  std::vector<std::string> sources;
  data::BatchLoader loader(calibration_set, data::MakeSequences(calibration_set, 1, 1), EvaluationLoader(config, 1));
  data::Batch batch;
  while (static_cast<int>(inputs.size()) < frames && loader.Next(&batch)) {
    inputs.push_back(batch.images);
    sources.push_back(calibration_set.frames[batch.frames[0].frame_index].image.string());
  }
  std::vector<integer_reference::GoldenCamera> cameras;
  if (!sources.empty()) cameras.push_back(DecodeCamera(sources[0]));
  integer_reference::GoldenSet golden =
      integer_reference::MakeGolden(bytes, HeadMode::kSlidingWindow, length, inputs, sources, cameras);
  const integer_reference::GoldenReplay replay = integer_reference::ReplayGolden(bytes, golden);
  if (replay.mismatched_values != 0) {
    throw std::runtime_error("export: the runtime disagrees with the integer reference on the golden frames (" +
                             std::to_string(replay.mismatched_values) + " values; first: " + replay.first_mismatch +
                             ")");
  }
  return golden;
}

}  // namespace

void CheckPositionRange(const data::Dataset& dataset, const std::string& where) {
  for (const data::FrameRecord& frame : dataset.frames) {
    for (int axis = 0; axis < 3; ++axis) {
      const double v = frame.pose.position[axis];
      if (std::abs(v) > kMaxPositionCoordinate) {
        char text[160];
        std::snprintf(text, sizeof(text), "%.1f m on axis %c", v, "xyz"[axis]);
        throw std::runtime_error(
            "export: " + where + ": " + frame.image.string() + " has its camera at " + text + ", outside the +-" +
            std::to_string(int(kMaxPositionCoordinate)) +
            " m the runtime's Q15.16 position output can hold (about +-32768 m): recentre the coordinates "
            "(subtract a local origin near the scene from every position, e.g. their mean), retrain and export again");
      }
    }
  }
}

PoseVariances PoseErrorVariances(const std::vector<geometry::CameraPose>& predicted,
                                 const std::vector<geometry::CameraPose>& truth) {
  if (predicted.empty() || predicted.size() != truth.size()) {
    throw std::invalid_argument("export: covariance: " + std::to_string(predicted.size()) + " poses against " +
                                std::to_string(truth.size()) + " ground truths");
  }
  double position[3] = {0, 0, 0}, orientation[3] = {0, 0, 0};
  for (size_t i = 0; i < predicted.size(); ++i) {
    const Eigen::Vector3d d = predicted[i].position - truth[i].position;
    // q_err = q_true^-1 q_pred: the predicted camera in the true camera's frame.
    const Eigen::AngleAxisd error(truth[i].orientation.conjugate() * predicted[i].orientation);
    double angle = error.angle();
    Eigen::Vector3d axis = error.axis();
    if (angle > M_PI) angle -= 2 * M_PI;  // the shorter way round
    const Eigen::Vector3d r = axis * angle;
    for (int k = 0; k < 3; ++k) position[k] += d[k] * d[k], orientation[k] += r[k] * r[k];
  }
  PoseVariances v;
  v.known = true;
  const double n = double(predicted.size());
  for (int k = 0; k < 3; ++k) v.position[k] = float(position[k] / n), v.orientation[k] = float(orientation[k] / n);
  v.held_out_frames = int32_t(predicted.size());
  return v;
}

std::filesystem::path GoldenPathFor(const std::filesystem::path& model_file) {
  std::filesystem::path golden = model_file;
  golden.replace_extension(".golden");
  return golden;
}

ExportReport ExportRun(const std::filesystem::path& run_dir, const std::filesystem::path& calibration_data,
                       const ExportOptions& options, const std::filesystem::path& model_file) {
  if (options.calibration_frames < 1) throw std::invalid_argument("export: --calib-frames must be at least 1");
  if (options.golden_frames < 0) throw std::invalid_argument("export: --golden must not be negative");
  const std::filesystem::path checkpoint = train::SelectCheckpoint(run_dir, options.checkpoint);
  FloatNetwork network = LoadFloatNetwork(checkpoint, options.threads);
  const train::TrainConfig& config = network.config;

  data::LoadOptions load;
  load.skip_bad = options.skip_bad;
  const data::Dataset calibration_set = data::LoadDataset(calibration_data, data::Split::kTrain, config.format, load);
  const std::string skipped = data::SkippedReport(calibration_set);
  if (!skipped.empty()) std::fprintf(stderr, "%s\n", skipped.c_str());
  CheckPositionRange(calibration_set, "calibration data " + calibration_data.string());
  const int length = std::max(1, config.sequence_length);
  const std::vector<data::Window> windows = CalibrationWindows(calibration_set, length, options.calibration_frames);
  if (windows.empty()) throw std::runtime_error("export: no calibration windows in " + calibration_data.string());

  ExportReport report;
  report.model_file = model_file;
  report.checkpoint_file = checkpoint;
  report.skipped_items = calibration_set.skipped.size();
  Calibrator calibrator(network.net, options);
  report.calibration_frames = Calibrate(calibrator, calibration_set, windows, config, length, options.progress);

  QuantizedModelWriter writer(calibrator, &report, model_file::ModelBuilderOptions{options.packed_weights});
  WriteNetwork(writer, network.net, config);
  model_file::ModelBuilder& b = writer.builder();
  AddExportMetadata(b, run_dir, checkpoint, config, options, calibration_data, report.calibration_frames);
  std::vector<uint8_t> bytes = b.Finish();
  if (options.covariance_frames > 0) {
    // Held-out frames: the calibration data's test split (none: the covariance stays unknown).
    const data::Dataset held_out = data::LoadDataset(calibration_data, data::Split::kTest, config.format, load);
    report.covariance = HeldOutVariances(bytes, held_out, config, length, options.covariance_frames, options.progress);
    if (report.covariance.known) {
      b.SetPoseCovariance(report.covariance);
      bytes = b.Finish();
    } else {
      std::fprintf(stderr, "export: %s has no test frames: the model's pose covariance stays unknown\n",
                   calibration_data.string().c_str());
    }
  }
  report.model_bytes = bytes.size();

  if (options.golden_frames > 0) {
    const integer_reference::GoldenSet golden =
        ExportGolden(bytes, calibration_set, config, length, options.golden_frames);
    report.golden_file = GoldenPathFor(model_file);
    report.golden_frames = static_cast<int>(golden.frames.size());
    model_file::WriteFileAtomically(report.golden_file.string(), integer_reference::SerializeGolden(golden, bytes));
  }
  model_file::WriteFileAtomically(model_file.string(), bytes);
  return report;
}

}  // namespace kestrel::exporter
