#include "trainer/model_file/random_model.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <functional>
#include <memory>
#include <optional>
#include <random>
#include <stdexcept>

#include "kestrel/kernels/reference.h"
#include "kestrel/output_shapes.h"
#include "kestrel/preprocess.h"
#include "trainer/data/input_config.h"
#include "trainer/model/network_size.h"
#include "trainer/model_file/input_spec.h"
#include "trainer/model_file/model_builder.h"
#include "trainer/util/progress.h"

namespace kestrel::model_file {
namespace {

constexpr double kUniformInt8Std = 73.61;  // std of integers uniform in [-127, 127]: sqrt((255^2 - 1) / 12)
constexpr double kRegressorScale = 1.0 / (1 << 20);
constexpr int32_t kCellIntegerBits = 4;
constexpr float kHiddenScale = 1.0f / 128;  // h = o * tanh(c) lies in (-1, 1)
constexpr int64_t kAccumulatorLimit = int64_t{1} << 31;

// The range of real values seen at a layer's output.
struct Range {
  double lo = 0.0;
  double hi = 0.0;
  void Add(double v) {
    lo = std::min(lo, v);
    hi = std::max(hi, v);
  }
  void Add(const Range& r) {
    Add(r.lo);
    Add(r.hi);
  }
};

struct Quantization {
  float scale;
  int32_t zero_point;
};

// Asymmetric int8 quantization of [lo, hi] (widened to contain 0, so the zero point exists).
Quantization QuantizationFor(const Range& r) {
  const double lo = std::min(r.lo, 0.0);
  double hi = std::max(r.hi, 0.0);
  if (hi - lo < 1e-6) hi = lo + 1e-6;
  const double scale = (hi - lo) / 255.0;
  const long zero_point = std::clamp<long>(std::lround(-128.0 - lo / scale), -128, 127);
  return {static_cast<float>(scale), static_cast<int32_t>(zero_point)};
}

// A tensor of the model with its values on the generator's frame (NHWC, dense).
struct Activation {
  int tensor = -1;
  int height = 1;
  int width = 1;
  int channels = 0;
  std::vector<int8_t> values;
};

// A convolution with weights whose output quantization is not chosen yet.
struct PendingConv {
  std::string name;
  const Activation* input = nullptr;  // valid until FinishConv
  int input_tensor = -1;
  int filter = -1;
  int bias = -1;
  int output = -1;
  int kernel = 1;
  int out_h = 0;
  int out_w = 0;
  int out_channels = 0;
  WindowGeometry geometry;
  std::vector<int8_t> weights;
  std::vector<int32_t> bias_values;
  Range range;  // of the ReLU outputs at the sampled positions
};

// The kernels' requantization for pairs from the builder; the vectors must outlive the result.
struct KernelRequantization {
  std::vector<int32_t> multiplier;
  std::vector<int32_t> shift;
  kernels::Requantization Make(int32_t zero_point, bool relu) const {
    kernels::Requantization r;
    r.multiplier = multiplier.data();
    r.shift = shift.data();
    r.count = static_cast<int32_t>(multiplier.size());
    r.output_zero_point = zero_point;
    r.output_min = relu ? zero_point : -128;
    r.output_max = 127;
    return r;
  }
};

KernelRequantization FromPairs(const std::vector<QuantizedMultiplier>& pairs) {
  KernelRequantization k;
  for (const auto& p : pairs) {
    k.multiplier.push_back(p.multiplier);
    k.shift.push_back(p.shift);
  }
  return k;
}

kernels::ConstInt8View View(const Activation& a) {
  return {a.values.data(), a.height, a.width, a.channels, a.channels};
}
kernels::Int8View MutableView(Activation& a) { return {a.values.data(), a.height, a.width, a.channels, a.channels}; }

class Generator {
 public:
  explicit Generator(const RandomModelOptions& options)
      : options_(options),
        rng_(options.seed),
        kernels_(kernels::ReferenceKernels()),
        builder_(ModelBuilderOptions{options.packed_weights}) {}

  std::vector<uint8_t> Build() {
    const std::vector<model::StageSpec> stages =
        options_.arch == RandomModelArch::kTiny ? TinyStages(options_.width) : model::GoogLeNetStages(options_.width);
    std::optional<util::Progress> progress;
    if (options_.progress && util::Progress::Enabled()) {
      progress.emplace("testmodel", static_cast<int64_t>(stages.size()) + 2, "layers");
    }
    const Activation feature = Backbone(stages, progress ? &*progress : nullptr);
    if (progress) progress->Update(static_cast<int64_t>(stages.size()) + 1, "heads");
    Heads(feature);
    AddMetadata();
    std::vector<uint8_t> bytes = builder_.Finish();
    if (progress) progress->Finish(std::to_string(bytes.size()) + " bytes");
    return bytes;
  }

 private:
  // The input, `stages` and the global average pool; returns the feature vector.
  Activation Backbone(const std::vector<model::StageSpec>& stages, util::Progress* progress) {
    Activation x = MakeInput();
    for (size_t i = 0; i < stages.size(); ++i) {
      const model::StageSpec& stage = stages[i];
      std::string name;
      switch (stage.kind) {
        case model::StageSpecKind::kConv:
          name = stage.conv.name;
          x = Conv(name, x, stage.conv.out_channels, stage.conv.kernel, stage.conv.stride, stage.conv.padding);
          break;
        case model::StageSpecKind::kMaxPool:
          name = stage.pool.name;
          x = MaxPool(name, x, stage.pool.kernel, stage.pool.stride, stage.pool.padding, stage.pool.ceil_mode);
          break;
        case model::StageSpecKind::kInception:
          name = stage.inception.name;
          x = Inception(stage.inception, x);
          break;
      }
      if (progress != nullptr) progress->Update(static_cast<int64_t>(i) + 1, name);
    }
    const Activation feature = GlobalAveragePool(x);
    for (auto& emit : backbone_ops_) emit();
    builder_.SetFeatureTensor(feature.tensor);
    return feature;
  }

  // The head on `feature`, its regressors and the pose output.
  void Heads(const Activation& feature) {
    int position = -1;
    int orientation = -1;
    const double position_std = 2.0;  // metres
    const std::vector<double> position_bias = {Uniform(-10, 10), Uniform(-10, 10), Uniform(0, 3)};
    const std::vector<double> orientation_bias = {1.0, 0.0, 0.0, 0.0};
    if (options_.head == RandomModelHead::kFullyConnected) {
      const Activation hidden = HiddenFullyConnected("fc", feature, options_.fc_units);
      position = Regressor("fc_position", hidden, 3, position_std, position_bias);
      orientation = Regressor("fc_orientation", hidden, 4, 0.3, orientation_bias);
    } else {
      const Activation h_position = LstmCell("lstm_position", feature, options_.lstm_units);
      const Activation h_orientation = LstmCell("lstm_orientation", feature, options_.lstm_units);
      position = Regressor("fc_position", h_position, 3, position_std, position_bias);
      orientation = Regressor("fc_orientation", h_orientation, 4, 0.3, orientation_bias);
    }
    const int pose = builder_.AddPoseTensor("pose");
    builder_.AddPoseOutput(Stage::kReadout, "pose", position, orientation, pose);
    builder_.SetOutputTensor(pose);
  }

  // The sequence length and how the model was made.
  void AddMetadata() {
    const int sequence = options_.sequence_length > 0                        ? options_.sequence_length
                         : options_.head == RandomModelHead::kFullyConnected ? 1
                                                                             : kDefaultLstmSequenceLength;
    builder_.SetSequenceLength(sequence);
    builder_.AddMetadata("generator", "kestrel testmodel");
    builder_.AddMetadata("arch", options_.arch == RandomModelArch::kTiny ? "tiny" : "googlenet");
    builder_.AddMetadata("head", options_.head == RandomModelHead::kLstm ? "lstm" : "fc");
    builder_.AddMetadata("input", std::to_string(options_.input_size));
    builder_.AddMetadata("width", std::to_string(options_.width));
    builder_.AddMetadata("seed", std::to_string(options_.seed));
  }

  double Uniform(double lo, double hi) { return std::uniform_real_distribution<double>(lo, hi)(rng_); }

  std::vector<int8_t> RandomWeights(size_t count) {
    std::uniform_int_distribution<int> value(-127, 127);
    std::vector<int8_t> w(count);
    for (auto& v : w) v = static_cast<int8_t>(value(rng_));
    return w;
  }

  // Per-channel scales for real weights of standard deviation `target_std`, each channel varied.
  std::vector<float> ChannelScales(int channels, double target_std) {
    std::vector<float> scales(static_cast<size_t>(channels));
    for (auto& s : scales) s = static_cast<float>(target_std / kUniformInt8Std * Uniform(0.75, 1.25));
    return scales;
  }

  // round(real / scale), kept inside the accumulator bound of a `terms`-product dot product.
  static int32_t QuantizeBias(double real, double scale, int64_t terms) {
    const double limit = static_cast<double>(kAccumulatorLimit - 1 - terms * 255 * 128);
    return static_cast<int32_t>(std::clamp(std::round(real / scale), -limit, limit));
  }

  static double RootMeanSquare(const Activation& a, float scale, int32_t zero_point) {
    double sum = 0.0;
    for (const int8_t v : a.values) sum += std::pow(double(scale) * (v - zero_point), 2);
    return std::max(std::sqrt(sum / std::max<size_t>(a.values.size(), 1)), 1e-6);
  }

  static int OutputSize(const std::string& name, int64_t size) {
    if (size < 1) {
      throw std::invalid_argument("test model: '" + name + "' has no output at this input size (increase --input)");
    }
    return static_cast<int>(size);
  }

  Activation MakeInput() {
    const int side = options_.input_size;
    if (side < 1 || side > kMaxImageSide) throw std::invalid_argument("test model: bad input size");
    data::InputConfig config;  // ImageNet normalisation, whole view, RGB
    config.width = config.height = side;
    config.resample = options_.resample;
    const fb::InputSpecT spec = MakeInputSpec(config);
    Activation input;
    input.tensor = builder_.AddActivation("input", fb::ElementType::INT8, {1, side, side, 3}, config.quantization.scale,
                                          config.quantization.zero_point);
    builder_.SetInput(spec, input.tensor);

    // One random RGB frame through the runtime's own preprocessing.
    std::vector<uint8_t> pixels(size_t(side) * side * 3);
    std::uniform_int_distribution<int> byte(0, 255);
    for (auto& p : pixels) p = static_cast<uint8_t>(byte(rng_));
    Frame frame;
    frame.pixels = pixels.data();
    frame.size_bytes = pixels.size();
    frame.width = frame.height = side;
    frame.stride_bytes = side * 3;
    frame.format = PixelFormat::kRgb888;
    const InputTransform transform = data::MakeInputTransform(config);
    input.height = input.width = side;
    input.channels = 3;
    input.values.resize(pixels.size());
    const Status status = Preprocess(frame, transform, CropOffset(), input.values.data(), input.values.size());
    if (!status.ok()) throw std::runtime_error(std::string("test model: preprocessing: ") + status.message());
    return input;
  }

  // Weights, bias and the output statistics of a ReLU convolution; queues the operator.
  std::shared_ptr<PendingConv> PrepareConv(const std::string& name, const Activation& in, int out_channels, int kernel,
                                           int stride, int pad) {
    auto conv = std::make_shared<PendingConv>();
    conv->name = name;
    conv->input = &in;
    conv->input_tensor = in.tensor;
    conv->kernel = kernel;
    conv->out_channels = out_channels;
    conv->geometry = WindowGeometry::Square(stride, pad);
    conv->out_h = OutputSize(name, ConvOutputSize(in.height, kernel, stride, pad, pad));
    conv->out_w = OutputSize(name, ConvOutputSize(in.width, kernel, stride, pad, pad));
    const int64_t fan_in = int64_t{kernel} * kernel * in.channels;
    conv->weights = RandomWeights(size_t(out_channels) * size_t(fan_in));
    conv->filter = builder_.AddWeights(name + "/filter", {out_channels, kernel, kernel, in.channels}, conv->weights,
                                       ChannelScales(out_channels, std::sqrt(2.0 / double(fan_in))));
    const double input_scale = builder_.scale(in.tensor);
    const std::vector<float>& weight_scales = builder_.tensor(conv->filter).quantization->scale;
    for (int o = 0; o < out_channels; ++o) {
      conv->bias_values.push_back(QuantizeBias(Uniform(-0.1, 0.1), input_scale * weight_scales[size_t(o)], fan_in));
    }
    conv->bias = builder_.AddBias(name + "/bias", conv->bias_values, in.tensor, conv->filter);

    conv->range = SampleOutputRange(*conv, in, stride, pad);
    backbone_ops_.push_back([this, conv] {
      builder_.AddConv2D(Stage::kBackbone, conv->name, conv->input_tensor, conv->filter, conv->bias, conv->output,
                         conv->geometry, true);
    });
    return conv;
  }

  // The range of the ReLU outputs of `conv` on `in` at up to kStatSamples random positions (all
  // of them when there are few), in real values.
  Range SampleOutputRange(const PendingConv& conv, const Activation& in, int stride, int pad) {
    const double input_scale = builder_.scale(in.tensor);
    const int32_t input_zero_point = builder_.zero_point(in.tensor);
    const std::vector<float>& weight_scales = builder_.tensor(conv.filter).quantization->scale;
    const int kernel = conv.kernel;
    const int out_channels = conv.out_channels;
    Range range;
    const int64_t total = int64_t{conv.out_h} * conv.out_w * out_channels;
    const int64_t samples = std::min<int64_t>(total, kStatSamples);
    std::uniform_int_distribution<int64_t> pick(0, total - 1);
    for (int64_t s = 0; s < samples; ++s) {
      const int64_t index = samples == total ? s : pick(rng_);
      const int o = static_cast<int>(index % out_channels);
      const int ox = static_cast<int>(index / out_channels % conv.out_w);
      const int oy = static_cast<int>(index / out_channels / conv.out_w);
      int64_t acc = conv.bias_values[size_t(o)];
      for (int ky = 0; ky < kernel; ++ky) {
        const int iy = oy * stride - pad + ky;
        if (iy < 0 || iy >= in.height) continue;
        for (int kx = 0; kx < kernel; ++kx) {
          const int ix = ox * stride - pad + kx;
          if (ix < 0 || ix >= in.width) continue;
          const int8_t* x = &in.values[(size_t(iy) * in.width + size_t(ix)) * size_t(in.channels)];
          const int8_t* w = &conv.weights[((size_t(o) * kernel + size_t(ky)) * kernel + size_t(kx)) * in.channels];
          for (int i = 0; i < in.channels; ++i) acc += (int64_t{x[i]} - input_zero_point) * w[i];
        }
      }
      range.Add(std::max(0.0, double(acc) * input_scale * weight_scales[size_t(o)]));
    }
    return range;
  }

  // Gives the convolution its output quantization and runs the reference kernel.
  Activation FinishConv(PendingConv& conv, const Quantization& q) {
    Activation out;
    out.height = conv.out_h;
    out.width = conv.out_w;
    out.channels = conv.out_channels;
    out.values.resize(size_t(out.height) * out.width * out.channels);
    out.tensor = builder_.AddActivation(conv.name, fb::ElementType::INT8, {1, out.height, out.width, out.channels},
                                        q.scale, q.zero_point);
    conv.output = out.tensor;
    const KernelRequantization requant =
        FromPairs(builder_.LayerRequantization(conv.input->tensor, conv.filter, out.tensor));
    kernels::Conv2DParams params;
    params.stride_h = conv.geometry.stride_h;
    params.stride_w = conv.geometry.stride_w;
    params.pad_top = conv.geometry.pad_top;
    params.pad_left = conv.geometry.pad_left;
    params.input_zero_point = builder_.zero_point(conv.input->tensor);
    params.requant = requant.Make(q.zero_point, true);
    kernels::ConvFilter filter;
    filter.data = conv.weights.data();
    filter.bias = conv.bias_values.data();
    filter.out_channels = conv.out_channels;
    filter.kernel_h = filter.kernel_w = conv.kernel;
    filter.in_channels = conv.input->channels;
    kernels_.conv2d(params, View(*conv.input), filter, MutableView(out));
    return out;
  }

  Activation Conv(const std::string& name, const Activation& in, int out_channels, int kernel, int stride, int pad) {
    const auto conv = PrepareConv(name, in, out_channels, kernel, stride, pad);
    return FinishConv(*conv, QuantizationFor(conv->range));
  }

  Activation MaxPool(const std::string& name, const Activation& in, int kernel, int stride, int pad, bool ceil_mode) {
    Activation out;
    out.height = OutputSize(name, PoolOutputSize(in.height, kernel, stride, pad, pad, ceil_mode));
    out.width = OutputSize(name, PoolOutputSize(in.width, kernel, stride, pad, pad, ceil_mode));
    out.channels = in.channels;
    out.values.resize(size_t(out.height) * out.width * out.channels);
    out.tensor = builder_.AddActivation(name, fb::ElementType::INT8, {1, out.height, out.width, out.channels},
                                        builder_.scale(in.tensor), builder_.zero_point(in.tensor));
    kernels::Pool2DParams params;
    params.filter_h = params.filter_w = kernel;
    params.stride_h = params.stride_w = stride;
    params.pad_top = params.pad_left = pad;
    kernels_.max_pool2d(params, View(in), MutableView(out));
    const int input = in.tensor, output = out.tensor;
    const WindowGeometry geometry = WindowGeometry::Square(stride, pad);
    backbone_ops_.push_back([=] {
      builder_.AddPool2D(Stage::kBackbone, name, fb::PoolKind::MAXIMUM, input, output, kernel, kernel, geometry,
                         ceil_mode);
    });
    return out;
  }

  // Four branches with one shared output quantization, concatenated along channels.
  Activation Inception(const model::InceptionSpec& spec, const Activation& in) {
    const std::string& n = spec.name;
    const auto b1 = PrepareConv(n + "/branch1", in, spec.ch1x1, 1, 1, 0);
    const Activation b2_reduce = Conv(n + "/branch2_reduce", in, spec.ch3x3_reduce, 1, 1, 0);
    const auto b2 = PrepareConv(n + "/branch2", b2_reduce, spec.ch3x3, 3, 1, 1);
    const Activation b3_reduce = Conv(n + "/branch3_reduce", in, spec.ch5x5_reduce, 1, 1, 0);
    const auto b3 = PrepareConv(n + "/branch3", b3_reduce, spec.ch5x5, 3, 1, 1);
    const Activation b4_pool = MaxPool(n + "/branch4_pool", in, 3, 1, 1, true);
    const auto b4 = PrepareConv(n + "/branch4", b4_pool, spec.pool_proj, 1, 1, 0);

    Range range;
    for (const auto& branch : {b1, b2, b3, b4}) range.Add(branch->range);
    const Quantization q = QuantizationFor(range);
    Activation out;
    out.height = b1->out_h;
    out.width = b1->out_w;
    out.channels = spec.out_channels();
    out.values.resize(size_t(out.height) * out.width * out.channels);
    out.tensor = builder_.AddActivation(n, fb::ElementType::INT8, {1, out.height, out.width, out.channels}, q.scale,
                                        q.zero_point);
    std::vector<int> inputs;
    int channel = 0;
    for (const auto& branch : {b1, b2, b3, b4}) {
      const Activation part = FinishConv(*branch, q);
      kernels::Int8View slice = MutableView(out);
      slice.data += channel;
      slice.channels = part.channels;
      kernels_.copy_channels(View(part), slice);
      channel += part.channels;
      inputs.push_back(part.tensor);
    }
    const int output = out.tensor;
    backbone_ops_.push_back([=] { builder_.AddConcat(Stage::kBackbone, n, inputs, output); });
    return out;
  }

  Activation GlobalAveragePool(const Activation& in) {
    Activation out;
    out.channels = in.channels;
    out.values.resize(size_t(in.channels));
    out.tensor = builder_.AddActivation("avgpool", fb::ElementType::INT8, {1, 1, 1, in.channels},
                                        builder_.scale(in.tensor), builder_.zero_point(in.tensor));
    kernels::Pool2DParams params;
    params.filter_h = in.height;
    params.filter_w = in.width;
    kernels_.average_pool2d(params, View(in), MutableView(out));
    const int input = in.tensor, output = out.tensor, h = in.height, w = in.width;
    backbone_ops_.push_back([=] {
      builder_.AddPool2D(Stage::kBackbone, "avgpool", fb::PoolKind::AVERAGE, input, output, h, w, WindowGeometry(),
                         false);
    });
    return out;
  }

  // FC + ReLU of the FC head, output range from all its real outputs.
  Activation HiddenFullyConnected(const std::string& name, const Activation& in, int units) {
    const int k = static_cast<int>(in.values.size());
    const std::vector<int8_t> weights = RandomWeights(size_t(units) * size_t(k));
    const int w = builder_.AddWeights(name + "/weights", {units, k}, weights, ChannelScales(units, std::sqrt(2.0 / k)));
    const double input_scale = builder_.scale(in.tensor);
    const int32_t input_zero_point = builder_.zero_point(in.tensor);
    const std::vector<float>& weight_scales = builder_.tensor(w).quantization->scale;
    std::vector<int32_t> bias;
    Range range;
    for (int o = 0; o < units; ++o) {
      bias.push_back(QuantizeBias(Uniform(-0.1, 0.1), input_scale * weight_scales[size_t(o)], k));
      int64_t acc = bias.back();
      for (int i = 0; i < k; ++i)
        acc += (int64_t{in.values[size_t(i)]} - input_zero_point) * weights[size_t(o) * k + i];
      range.Add(std::max(0.0, double(acc) * input_scale * weight_scales[size_t(o)]));
    }
    const int b = builder_.AddBias(name + "/bias", bias, in.tensor, w);
    const Quantization q = QuantizationFor(range);
    Activation out;
    out.channels = units;
    out.values.resize(size_t(units));
    out.tensor = builder_.AddActivation(name, fb::ElementType::INT8, {1, units}, q.scale, q.zero_point);
    builder_.AddFullyConnected(Stage::kReadout, name, in.tensor, w, b, out.tensor, true);
    const KernelRequantization requant = FromPairs(builder_.LayerRequantization(in.tensor, w, out.tensor));
    kernels::FullyConnectedParams params;
    params.input_size = k;
    params.output_size = units;
    params.input_zero_point = input_zero_point;
    params.requant = requant.Make(q.zero_point, true);
    kernels_.fully_connected_int8(params, in.values.data(), weights.data(), bias.data(), out.values.data());
    return out;
  }

  // An int32 regressor (FC 3 or FC 4) whose real outputs have about `target_std` spread around
  // `bias_real`. Returns the output tensor.
  int Regressor(const std::string& name, const Activation& in, int outputs, double target_std,
                const std::vector<double>& bias_real) {
    const int k = static_cast<int>(in.values.size());
    const double input_scale = builder_.scale(in.tensor);
    const double rms = RootMeanSquare(in, builder_.scale(in.tensor), builder_.zero_point(in.tensor));
    const int w = builder_.AddWeights(name + "/weights", {outputs, k}, RandomWeights(size_t(outputs) * size_t(k)),
                                      ChannelScales(outputs, target_std / (std::sqrt(double(k)) * rms)));
    const std::vector<float>& weight_scales = builder_.tensor(w).quantization->scale;
    std::vector<int32_t> bias;
    for (int o = 0; o < outputs; ++o) {
      bias.push_back(QuantizeBias(bias_real.at(size_t(o)), input_scale * weight_scales[size_t(o)], k));
    }
    const int b = builder_.AddBias(name + "/bias", bias, in.tensor, w);
    const int out =
        builder_.AddActivation(name, fb::ElementType::INT32, {1, outputs}, static_cast<float>(kRegressorScale), 0);
    builder_.AddFullyConnected(Stage::kReadout, name, in.tensor, w, b, out, false);
    return out;
  }

  // One LSTM cell on `x`, weights scaled so the gate pre-activations have unit spread; its
  // hidden output after one step from zero state.
  Activation LstmCell(const std::string& name, const Activation& x, int units) {
    const int k = static_cast<int>(x.values.size());
    const int rows = 4 * units;
    const double x_scale = builder_.scale(x.tensor);
    const double x_rms = RootMeanSquare(x, builder_.scale(x.tensor), builder_.zero_point(x.tensor));
    const std::vector<int8_t> wx_values = RandomWeights(size_t(rows) * size_t(k));
    const std::vector<int8_t> wh_values = RandomWeights(size_t(rows) * size_t(units));
    const int wx = builder_.AddWeights(name + "/input_weights", {rows, k}, wx_values,
                                       ChannelScales(rows, 1.0 / (std::sqrt(double(k)) * x_rms)));
    const int wh = builder_.AddWeights(name + "/recurrent_weights", {rows, units}, wh_values,
                                       ChannelScales(rows, 1.0 / (std::sqrt(double(units)) * 0.5)));
    const std::vector<float>& wx_scales = builder_.tensor(wx).quantization->scale;
    std::vector<int32_t> bias;
    for (int r = 0; r < rows; ++r) {
      const bool forget_gate = r >= units && r < 2 * units;  // rows: input, forget, cell, output
      const double real = forget_gate ? 1.0 : Uniform(-0.1, 0.1);
      bias.push_back(QuantizeBias(real, x_scale * wx_scales[size_t(r)], k));
    }
    const int b = builder_.AddBias(name + "/bias", bias, x.tensor, wx);
    const int h_state = builder_.AddState(name + "/h_state", fb::ElementType::INT8, {1, units}, kHiddenScale, 0);
    const int c_state = builder_.AddState(name + "/c_state", fb::ElementType::INT16, {1, units},
                                          std::ldexp(1.0f, -(15 - kCellIntegerBits)), 0);
    Activation h;
    h.channels = units;
    h.values.resize(size_t(units));
    h.tensor = builder_.AddActivation(name + "/h", fb::ElementType::INT8, {1, units}, kHiddenScale, 0);
    builder_.AddLstmCell(Stage::kRecurrent, name, x.tensor, wx, wh, b, h_state, c_state, h.tensor, kCellIntegerBits);

    const fb::LstmCellOptionsT& o = *builder_.model().head_recurrent.back()->options.AsLstmCellOptions();
    kernels::LstmCellParams params;
    params.input_size = k;
    params.units = units;
    params.input_zero_point = builder_.zero_point(x.tensor);
    params.hidden_zero_point = 0;
    params.input_multiplier = o.input_requant->multiplier.data();
    params.input_shift = o.input_requant->shift.data();
    params.recurrent_multiplier = o.recurrent_requant->multiplier.data();
    params.recurrent_shift = o.recurrent_requant->shift.data();
    params.hidden_multiplier = o.hidden_requant->multiplier[0];
    params.hidden_shift = o.hidden_requant->shift[0];
    params.cell_integer_bits = kCellIntegerBits;
    kernels::LstmWeights weights;
    weights.input_weights = wx_values.data();
    weights.recurrent_weights = wh_values.data();
    weights.bias = bias.data();
    std::vector<int8_t> hidden(size_t(units), 0);
    std::vector<int16_t> cell(size_t(units), 0);
    kernels_.lstm_cell(params, x.values.data(), weights, hidden.data(), cell.data(), h.values.data());
    return h;
  }

  RandomModelOptions options_;
  std::mt19937 rng_;
  const kernels::KernelTable& kernels_;
  ModelBuilder builder_;
  std::vector<std::function<void()>> backbone_ops_;  // in execution order, added once all exist
};

}  // namespace

std::vector<model::StageSpec> TinyStages(double width) {
  auto c = [width](int channels) { return model::ScaledChannels(channels, width); };
  std::vector<model::StageSpec> stages;
  stages.push_back({model::StageSpecKind::kConv, {"conv1", 3, c(16), 3, 2, 1}, {}, {}});
  stages.push_back({model::StageSpecKind::kMaxPool, {}, {"maxpool1", 3, 2, 0, true}, {}});
  stages.push_back({model::StageSpecKind::kConv, {"conv2", c(16), c(32), 1, 1, 0}, {}, {}});
  const model::InceptionSpec a{"inception_a", c(32), c(16), c(16), c(24), c(8), c(8), c(8)};
  stages.push_back({model::StageSpecKind::kInception, {}, {}, a});
  stages.push_back({model::StageSpecKind::kMaxPool, {}, {"maxpool2", 2, 2, 0, true}, {}});
  const model::InceptionSpec b{"inception_b", a.out_channels(), c(24), c(16), c(32), c(8), c(16), c(8)};
  stages.push_back({model::StageSpecKind::kInception, {}, {}, b});
  return stages;
}

namespace {

// The model's sizes (model/network_size.h) before anything is allocated: a large --width or
// unit count would otherwise allocate for tens of seconds and end in std::bad_alloc.
void RequireSizesWithinBounds(const RandomModelOptions& options) {
  const std::string width = "--width " + model::CountText(options.width);
  if (options.width > model::kMaxWidthMultiplier) {
    throw std::invalid_argument("test model: " + width + ": at most " + model::CountText(model::kMaxWidthMultiplier));
  }
  const std::vector<model::StageSpec> stages =
      options.arch == RandomModelArch::kTiny ? TinyStages(options.width) : model::GoogLeNetStages(options.width);
  model::NetworkSize size = model::EstimateBackbone(stages, 3, options.input_size, options.input_size);
  const double features = stages.back().inception.out_channels();
  std::string head;
  if (options.head == RandomModelHead::kLstm) {
    model::AddLstmHead(features, options.lstm_units, &size);
    head = "--lstm-units " + std::to_string(options.lstm_units);
  } else {
    model::AddFcHead(features, options.fc_units, &size);
    head = "--fc-units " + std::to_string(options.fc_units);
  }
  const std::string network = width + ", --input " + std::to_string(options.input_size);
  if (size.parameters > model::kMaxParameters) {
    throw std::invalid_argument("test model: " + network + ", " + head + ": the model would have " +
                                model::CountText(size.parameters) + " parameters, more than the bound of " +
                                model::CountText(model::kMaxParameters) + " (2^28; docs/reliability.md)");
  }
  const double tensor_bound = double(Model::kMaxTensorElements);
  if (size.largest_weight > tensor_bound) {
    throw std::invalid_argument("test model: " + network + ", " + head + ": weight tensor " + size.largest_weight_name +
                                " would have " + model::CountText(size.largest_weight) +
                                " elements, more than a model's tensor may have (" + model::CountText(tensor_bound) +
                                ", Model::kMaxTensorElements)");
  }
  if (size.largest_activation > tensor_bound) {
    throw std::invalid_argument("test model: " + network + ": activation " + size.largest_activation_name +
                                " would have " + model::CountText(size.largest_activation) +
                                " elements, more than a model's tensor may have (" + model::CountText(tensor_bound) +
                                ", Model::kMaxTensorElements)");
  }
}

}  // namespace

std::vector<uint8_t> GenerateRandomModel(const RandomModelOptions& options) {
  if (options.width <= 0.0 || options.fc_units < 1 || options.lstm_units < 1 || options.sequence_length < 0 ||
      options.sequence_length > Model::kMaxSequenceLength) {
    throw std::invalid_argument("test model: width, fc_units and lstm_units must be positive, sequence_length in 0.." +
                                std::to_string(Model::kMaxSequenceLength));
  }
  RequireSizesWithinBounds(options);
  return Generator(options).Build();
}

RandomModelArch ParseRandomModelArch(const std::string& name) {
  if (name == "googlenet") return RandomModelArch::kGoogLeNet;
  if (name == "tiny") return RandomModelArch::kTiny;
  throw std::invalid_argument("unknown architecture '" + name + "' (googlenet or tiny)");
}

RandomModelHead ParseRandomModelHead(const std::string& name) {
  if (name == "fc") return RandomModelHead::kFullyConnected;
  if (name == "lstm") return RandomModelHead::kLstm;
  throw std::invalid_argument("unknown head '" + name + "' (fc or lstm)");
}

}  // namespace kestrel::model_file
