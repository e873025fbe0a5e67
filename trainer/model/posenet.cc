#include "trainer/model/posenet.h"

#include <stdexcept>

namespace kestrel::model {
namespace {

namespace nn = torch::nn;

constexpr const char* kAuxSourceStages[] = {"inception4a", "inception4d"};

ConvSpec Conv1x1(int64_t in, int64_t out) { return {"", static_cast<int>(in), static_cast<int>(out), 1, 1, 0}; }
ConvSpec Conv3x3(int64_t in, int64_t out) { return {"", static_cast<int>(in), static_cast<int>(out), 3, 1, 1}; }

}  // namespace

ConvBnReluImpl::ConvBnReluImpl(const ConvSpec& spec_) : spec(spec_) {
  conv = register_module("conv", nn::Conv2d(nn::Conv2dOptions(spec.in_channels, spec.out_channels, spec.kernel)
                                                .stride(spec.stride)
                                                .padding(spec.padding)
                                                .bias(false)));
  bn = register_module("bn", nn::BatchNorm2d(nn::BatchNormOptions(spec.out_channels).eps(1e-3)));
}

torch::Tensor ConvBnReluImpl::forward(const torch::Tensor& x) {
  const torch::Tensor y = conv->forward(x);
  return torch::relu(is_training() && training_batch_norm ? training_batch_norm(*bn, y) : bn->forward(y));
}

InceptionImpl::InceptionImpl(const InceptionSpec& s) {
  branch1 = register_module("branch1", ConvBnRelu(Conv1x1(s.in_channels, s.ch1x1)));
  branch2 = register_module("branch2", nn::Sequential(ConvBnRelu(Conv1x1(s.in_channels, s.ch3x3_reduce)),
                                                      ConvBnRelu(Conv3x3(s.ch3x3_reduce, s.ch3x3))));
  branch3 = register_module("branch3", nn::Sequential(ConvBnRelu(Conv1x1(s.in_channels, s.ch5x5_reduce)),
                                                      ConvBnRelu(Conv3x3(s.ch5x5_reduce, s.ch5x5))));
  branch4 = register_module("branch4",
                            nn::Sequential(nn::MaxPool2d(nn::MaxPool2dOptions(3).stride(1).padding(1).ceil_mode(true)),
                                           ConvBnRelu(Conv1x1(s.in_channels, s.pool_proj))));
}

torch::Tensor InceptionImpl::forward(const torch::Tensor& x) {
  return torch::cat({branch1->forward(x), branch2->forward(x), branch3->forward(x), branch4->forward(x)}, 1);
}

std::vector<std::pair<std::string, ConvBnRelu>> InceptionImpl::named_convs() const {
  return {{"branch1", branch1},
          {"branch2.0", ConvBnRelu(branch2->ptr<ConvBnReluImpl>(0))},
          {"branch2.1", ConvBnRelu(branch2->ptr<ConvBnReluImpl>(1))},
          {"branch3.0", ConvBnRelu(branch3->ptr<ConvBnReluImpl>(0))},
          {"branch3.1", ConvBnRelu(branch3->ptr<ConvBnReluImpl>(1))},
          {"branch4.1", ConvBnRelu(branch4->ptr<ConvBnReluImpl>(1))}};
}

GoogLeNetBackboneImpl::GoogLeNetBackboneImpl(BackboneOptions options_) : options(options_) {
  std::vector<StageSpec> specs = GoogLeNetStages(options.width_multiplier());
  specs.front().conv.in_channels = static_cast<int>(options.input_channels());
  for (const StageSpec& spec : specs) {
    torch::nn::AnyModule module;
    switch (spec.kind) {
      case StageSpecKind::kConv:
        module = torch::nn::AnyModule(register_module(spec.conv.name, ConvBnRelu(spec.conv)));
        break;
      case StageSpecKind::kMaxPool:
        module =
            torch::nn::AnyModule(register_module(spec.pool.name, nn::MaxPool2d(nn::MaxPool2dOptions(spec.pool.kernel)
                                                                                   .stride(spec.pool.stride)
                                                                                   .padding(spec.pool.padding)
                                                                                   .ceil_mode(spec.pool.ceil_mode))));
        break;
      case StageSpecKind::kInception:
        module = torch::nn::AnyModule(register_module(spec.inception.name, Inception(spec.inception)));
        feature_channels_ = spec.inception.out_channels();
        for (const char* source : kAuxSourceStages) {
          if (spec.inception.name == source) {
            aux_source_stages_.push_back(stages_.size());
            aux_source_channels_.push_back(spec.inception.out_channels());
          }
        }
        break;
    }
    stages_.push_back({spec, std::move(module)});
  }
  if (aux_source_stages_.size() != std::size(kAuxSourceStages)) {
    throw std::logic_error("GoogLeNetStages lacks inception4a or inception4d (the auxiliary heads' inputs)");
  }
}

BackboneOutput GoogLeNetBackboneImpl::forward(const torch::Tensor& x, bool with_aux_sources) {
  BackboneOutput out;
  torch::Tensor y = x;
  for (size_t i = 0; i < stages_.size(); ++i) {
    y = stages_[i].module.forward(y);
    if (with_aux_sources && (i == aux_source_stages_[0] || i == aux_source_stages_[1])) out.aux_sources.push_back(y);
  }
  out.features = y.mean({2, 3});  // global average pool
  return out;
}

std::vector<std::pair<std::string, ConvBnRelu>> GoogLeNetBackboneImpl::named_convs() const {
  std::vector<std::pair<std::string, ConvBnRelu>> convs;
  for (const StageModule& stage : stages_) {
    if (stage.spec.kind == StageSpecKind::kConv) {
      convs.emplace_back(stage.spec.conv.name,
                         ConvBnRelu(std::dynamic_pointer_cast<ConvBnReluImpl>(stage.module.ptr())));
    } else if (stage.spec.kind == StageSpecKind::kInception) {
      for (auto& [name, conv] : stage.module.ptr()->as<InceptionImpl>()->named_convs()) {
        convs.emplace_back(stage.spec.inception.name + "." + name, conv);
      }
    }
  }
  return convs;
}

int64_t GoogLeNetBackboneImpl::MultiplyAdds(int64_t height, int64_t width) {
  torch::NoGradGuard no_grad;
  const bool was_training = is_training();
  eval();
  const torch::Device device = parameters().front().device();
  torch::Tensor y = torch::zeros({1, options.input_channels(), height, width}, torch::TensorOptions(device));
  int64_t total = 0;
  for (StageModule& stage : stages_) {
    y = stage.module.forward(y);
    // Every conv of an inception block runs at the block's output resolution (1x1 convs, 3x3
    // convs with padding 1 and the 3x3/1 pad 1 pool all keep the size).
    const int64_t output_pixels = y.size(2) * y.size(3);
    if (stage.spec.kind == StageSpecKind::kConv) {
      total += stage.module.ptr()->as<ConvBnReluImpl>()->conv->weight.numel() * output_pixels;
    } else if (stage.spec.kind == StageSpecKind::kInception) {
      for (const auto& [name, conv] : stage.module.ptr()->as<InceptionImpl>()->named_convs()) {
        total += conv->conv->weight.numel() * output_pixels;
      }
    }
  }
  train(was_training);
  return total;
}

FcHeadImpl::FcHeadImpl(FcHeadOptions options_) : options(options_) {
  fc = register_module("fc", nn::Linear(options.in_features(), options.fc_features()));
  dropout = register_module("dropout", nn::Dropout(options.dropout()));
  fc_position = register_module("fc_position", nn::Linear(options.fc_features(), 3));
  fc_orientation = register_module("fc_orientation", nn::Linear(options.fc_features(), 4));
}

PosePrediction FcHeadImpl::forward(const torch::Tensor& features) {
  const torch::Tensor x = dropout->forward(torch::relu(fc->forward(features)));
  return {fc_position->forward(x), fc_orientation->forward(x)};
}

int64_t FcHeadImpl::MultiplyAdds() const {
  return fc->weight.numel() + fc_position->weight.numel() + fc_orientation->weight.numel();
}

LstmHeadImpl::LstmHeadImpl(LstmHeadOptions options_) : options(options_) {
  position_cell = register_module("position_cell", nn::LSTMCell(options.in_features(), options.hidden()));
  orientation_cell = register_module("orientation_cell", nn::LSTMCell(options.in_features(), options.hidden()));
  dropout = register_module("dropout", nn::Dropout(options.dropout()));
  fc_position = register_module("fc_position", nn::Linear(options.hidden(), 3));
  fc_orientation = register_module("fc_orientation", nn::Linear(options.hidden(), 4));
}

PosePrediction LstmHeadImpl::forward(const torch::Tensor& features) {
  TORCH_CHECK(features.dim() == 3, "LstmHead expects features [B, L, C], got ", features.sizes());
  std::vector<torch::Tensor> positions, orientations;
  torch::optional<std::tuple<torch::Tensor, torch::Tensor>> position_state, orientation_state;
  for (int64_t step = 0; step < features.size(1); ++step) {
    const torch::Tensor x = features.select(1, step);
    position_state = position_cell->forward(x, position_state);
    orientation_state = orientation_cell->forward(x, orientation_state);
    positions.push_back(fc_position->forward(dropout->forward(std::get<0>(*position_state))));
    orientations.push_back(fc_orientation->forward(dropout->forward(std::get<0>(*orientation_state))));
  }
  return {torch::stack(positions, 1), torch::stack(orientations, 1)};
}

int64_t LstmHeadImpl::MultiplyAdds() const {
  return position_cell->weight_ih.numel() + position_cell->weight_hh.numel() + orientation_cell->weight_ih.numel() +
         orientation_cell->weight_hh.numel() + fc_position->weight.numel() + fc_orientation->weight.numel();
}

AuxHeadImpl::AuxHeadImpl(AuxHeadOptions options_) : options(options_) {
  constexpr int64_t kPooledPixels = 4 * 4;
  conv = register_module("conv", ConvBnRelu(Conv1x1(options.in_channels(), options.conv_channels())));
  fc = register_module("fc", nn::Linear(options.conv_channels() * kPooledPixels, options.fc_features()));
  dropout = register_module("dropout", nn::Dropout(options.dropout()));
  fc_position = register_module("fc_position", nn::Linear(options.fc_features(), 3));
  fc_orientation = register_module("fc_orientation", nn::Linear(options.fc_features(), 4));
}

PosePrediction AuxHeadImpl::forward(const torch::Tensor& x) {
  torch::Tensor y = conv->forward(torch::adaptive_avg_pool2d(x, {4, 4})).flatten(1);
  y = dropout->forward(torch::relu(fc->forward(y)));
  return {fc_position->forward(y), fc_orientation->forward(y)};
}

PoseNetImpl::PoseNetImpl(PoseNetOptions options_) : options(options_) {
  const double width = options.width_multiplier();
  backbone = register_module(
      "backbone",
      GoogLeNetBackbone(BackboneOptions().width_multiplier(width).input_channels(options.input_channels())));
  const int64_t features = backbone->feature_channels();
  if (options.head() == HeadKind::kFc) {
    fc_head = register_module("fc_head", FcHead(FcHeadOptions(options.fc_head()).in_features(features)));
  } else {
    lstm_head = register_module("lstm_head", LstmHead(LstmHeadOptions(options.lstm_head()).in_features(features)));
  }
  position_offset = register_buffer("position_offset", torch::zeros({3}));
  position_scale = register_buffer("position_scale", torch::ones({1}));
  if (options.aux_heads()) {
    // Scaled with the backbone so that small configurations stay small (width 1: 128, 1024).
    auto aux_options = [&](int64_t in_channels) {
      return AuxHeadOptions(in_channels)
          .conv_channels(ScaledChannels(128, width))
          .fc_features(ScaledChannels(1024, width));
    };
    aux1 = register_module("aux1", AuxHead(aux_options(backbone->aux_source_channels()[0])));
    aux2 = register_module("aux2", AuxHead(aux_options(backbone->aux_source_channels()[1])));
  }
}

torch::Tensor PoseNetImpl::Dequantize(const torch::Tensor& frames) const {
  TORCH_CHECK(frames.scalar_type() == torch::kChar, "PoseNet expects int8 frames, got ", frames.scalar_type());
  TORCH_CHECK(frames.dim() == 5, "PoseNet expects frames [B, L, H, W, C], got ", frames.sizes());
  TORCH_CHECK(frames.size(2) == options.input_height() && frames.size(3) == options.input_width() &&
                  frames.size(4) == options.input_channels(),
              "PoseNet was built for ", options.input_height(), "x", options.input_width(), "x",
              options.input_channels(), " (H x W x C) frames, got ", frames.sizes());
  return frames.flatten(0, 1)
      .to(torch::kFloat)
      .sub(static_cast<double>(options.input_zero_point()))
      .mul(options.input_scale())
      .permute({0, 3, 1, 2})
      .contiguous(options.channels_last() ? torch::MemoryFormat::ChannelsLast : torch::MemoryFormat::Contiguous);
}

PoseNetOutput PoseNetImpl::forward(const torch::Tensor& frames) {
  const torch::Tensor windows = frames.dim() == 4 ? frames.unsqueeze(1) : frames;
  const int64_t batch = windows.size(0);
  const int64_t length = windows.size(1);
  const bool with_aux = options.aux_heads() && is_training();
  BackboneOutput features = backbone->forward(Dequantize(windows), with_aux);

  auto per_window = [&](const PosePrediction& p) -> PosePrediction {
    return {position_offset + position_scale * p.position.view({batch, length, 3}),
            p.orientation.view({batch, length, 4})};
  };
  PoseNetOutput out;
  // The feature count spelled out: a rank's part of a batch may have no window.
  out.pose = Head(features.features.view({batch, length, features.features.size(1)}));
  if (with_aux) {
    out.aux.push_back(per_window(aux1->forward(features.aux_sources[0])));
    out.aux.push_back(per_window(aux2->forward(features.aux_sources[1])));
  }
  return out;
}

PosePrediction PoseNetImpl::Head(const torch::Tensor& features) {
  PosePrediction pose;
  if (options.head() == HeadKind::kFc) {
    const PosePrediction p = fc_head->forward(features.flatten(0, 1));
    pose = {p.position.view({features.size(0), features.size(1), 3}),
            p.orientation.view({features.size(0), features.size(1), 4})};
  } else {
    pose = lstm_head->forward(features);
  }
  pose.position = position_offset + position_scale * pose.position;
  return pose;
}

void PoseNetImpl::SetPositionFrame(const torch::Tensor& offset, double scale) {
  TORCH_CHECK(offset.numel() == 3 && scale > 0, "SetPositionFrame: needs 3 offsets and a positive scale");
  torch::NoGradGuard no_grad;
  position_offset.copy_(offset.reshape({3}));
  position_scale.fill_(scale);
}

int64_t PoseNetImpl::MultiplyAdds() {
  const int64_t head = options.head() == HeadKind::kFc ? fc_head->MultiplyAdds() : lstm_head->MultiplyAdds();
  return backbone->MultiplyAdds(options.input_height(), options.input_width()) + head;
}

}  // namespace kestrel::model
