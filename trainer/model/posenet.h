// The float network in libtorch (PyTorch C++ frontend style: options structs, TORCH_MODULE):
// a GoogLeNet backbone built from googlenet_spec.h, a PoseNet or LSTM head, and the optional
// PoseNet auxiliary heads.
//
// Module and parameter names follow torchvision ("conv1.conv.weight",
// "inception3a.branch2.1.bn.running_var", ...), so pretrained weights map by structure and the
// exporter finds every layer by the spec's names.
//
// Input: int8 NHWC frames as the runtime's preprocessing writes them, [B, L, H, W, C] (or
// [B, H, W, C] for L = 1). The forward starts by dequantizing them, real = scale * (q - zp),
// and permuting to NCHW.
#ifndef KESTREL_TRAINER_MODEL_POSENET_H_
#define KESTREL_TRAINER_MODEL_POSENET_H_

#include <cstdint>
#include <functional>
#include <string>
#include <utility>
#include <vector>

#include <torch/torch.h>

#include "trainer/model/googlenet_spec.h"
#include "trainer/model/head_kind.h"

namespace kestrel::model {

// conv (no bias) -> BatchNorm (eps 1e-3, torchvision's BasicConv2d) -> ReLU.
class ConvBnReluImpl : public torch::nn::Module {
 public:
  explicit ConvBnReluImpl(const ConvSpec& spec);
  torch::Tensor forward(const torch::Tensor& x);

  ConvSpec spec;
  torch::nn::Conv2d conv{nullptr};
  torch::nn::BatchNorm2d bn{nullptr};
  // How a training forward normalises. Unset: `bn` itself, with the statistics of this
  // process's batch. Data-parallel training sets a function that takes them over every
  // process's part of the batch (trainer/train/data_parallel.h). Eval mode always uses `bn`.
  std::function<torch::Tensor(torch::nn::BatchNorm2dImpl& bn, const torch::Tensor& x)> training_batch_norm;
};
TORCH_MODULE(ConvBnRelu);

// The four branches of googlenet_spec.h's InceptionSpec, concatenated along channels.
class InceptionImpl : public torch::nn::Module {
 public:
  explicit InceptionImpl(const InceptionSpec& spec);
  torch::Tensor forward(const torch::Tensor& x);

  // Every ConvBnRelu of the block in branch order, with its torchvision name: branch1,
  // branch2.0, branch2.1, branch3.0, branch3.1, branch4.1.
  std::vector<std::pair<std::string, ConvBnRelu>> named_convs() const;

  ConvBnRelu branch1{nullptr};
  torch::nn::Sequential branch2{nullptr};
  torch::nn::Sequential branch3{nullptr};
  torch::nn::Sequential branch4{nullptr};
};
TORCH_MODULE(Inception);

struct BackboneOptions {
  TORCH_ARG(double, width_multiplier) = 1.0;
  TORCH_ARG(int64_t, input_channels) = 3;  // 1 for gray networks: conv1 then takes one channel
};

struct BackboneOutput {
  torch::Tensor features;                  // [N, C]: global average pool of the last stage
  std::vector<torch::Tensor> aux_sources;  // outputs of inception4a and inception4d, when asked
};

// The GoogLeNet stages of GoogLeNetStages(width), registered under the spec's names.
class GoogLeNetBackboneImpl : public torch::nn::Module {
 public:
  explicit GoogLeNetBackboneImpl(BackboneOptions options = {});
  // x: float NCHW.
  BackboneOutput forward(const torch::Tensor& x, bool with_aux_sources = false);

  // Multiply-adds of one frame of height x width, measured by running the stages on zeros:
  // every convolution contributes (weight elements) * (output pixels).
  int64_t MultiplyAdds(int64_t height, int64_t width);

  // The stage modules in execution order, with their spec.
  struct StageModule {
    StageSpec spec;
    torch::nn::AnyModule module;
  };
  const std::vector<StageModule>& stages() const { return stages_; }
  // Every ConvBnRelu in execution order with its torchvision name ("inception3a.branch2.1").
  std::vector<std::pair<std::string, ConvBnRelu>> named_convs() const;

  int64_t feature_channels() const { return feature_channels_; }
  // Channels at inception4a and inception4d (the auxiliary heads' inputs).
  std::vector<int64_t> aux_source_channels() const { return aux_source_channels_; }

  BackboneOptions options;

 private:
  std::vector<StageModule> stages_;
  int64_t feature_channels_ = 0;
  std::vector<int64_t> aux_source_channels_;
  std::vector<size_t> aux_source_stages_;
};
TORCH_MODULE(GoogLeNetBackbone);

// Position and raw (unnormalised) orientation quaternion (w, x, y, z) per frame.
struct PosePrediction {
  torch::Tensor position;     // [..., 3]
  torch::Tensor orientation;  // [..., 4]
};

struct FcHeadOptions {
  FcHeadOptions(int64_t in_features = 0) : in_features_(in_features) {}
  TORCH_ARG(int64_t, in_features);  // PoseNet sets the backbone's feature channels
  TORCH_ARG(int64_t, fc_features) = 2048;
  TORCH_ARG(double, dropout) = 0.5;
};

// PoseNet's head: FC -> ReLU -> dropout -> (xyz 3, quaternion 4).
class FcHeadImpl : public torch::nn::Module {
 public:
  explicit FcHeadImpl(FcHeadOptions options);
  PosePrediction forward(const torch::Tensor& features);  // [N, C] -> [N, 3], [N, 4]
  int64_t MultiplyAdds() const;                           // per frame

  FcHeadOptions options;
  torch::nn::Linear fc{nullptr};
  torch::nn::Dropout dropout{nullptr};
  torch::nn::Linear fc_position{nullptr};
  torch::nn::Linear fc_orientation{nullptr};
};
TORCH_MODULE(FcHead);

struct LstmHeadOptions {
  LstmHeadOptions(int64_t in_features = 0) : in_features_(in_features) {}
  TORCH_ARG(int64_t, in_features);  // PoseNet sets the backbone's feature channels
  TORCH_ARG(int64_t, hidden) = 64;
  TORCH_ARG(double, dropout) = 0.5;
};

// The paper's LSTM head: two parallel LSTM cells (torch::nn::LSTMCell, gate rows in the order
// input, forget, cell, output), one for position and one for orientation, both fed the pooled
// features of each frame of the window from a zero state; dropout on the hidden state, then
// xyz 3 / quaternion 4 at every step.
class LstmHeadImpl : public torch::nn::Module {
 public:
  explicit LstmHeadImpl(LstmHeadOptions options);
  PosePrediction forward(const torch::Tensor& features);  // [B, L, C] -> [B, L, 3], [B, L, 4]
  int64_t MultiplyAdds() const;                           // per frame (one step)

  LstmHeadOptions options;
  torch::nn::LSTMCell position_cell{nullptr};
  torch::nn::LSTMCell orientation_cell{nullptr};
  torch::nn::Dropout dropout{nullptr};
  torch::nn::Linear fc_position{nullptr};
  torch::nn::Linear fc_orientation{nullptr};
};
TORCH_MODULE(LstmHead);

struct AuxHeadOptions {
  AuxHeadOptions(int64_t in_channels) : in_channels_(in_channels) {}
  TORCH_ARG(int64_t, in_channels);
  TORCH_ARG(int64_t, conv_channels) = 128;
  TORCH_ARG(int64_t, fc_features) = 1024;
  TORCH_ARG(double, dropout) = 0.7;
};

// PoseNet's auxiliary regressors (torchvision's InceptionAux with a pose output): adaptive
// average pool to 4x4 (5x5 / 3 at 14x14), 1x1 conv-BN-ReLU, FC -> ReLU -> dropout -> xyz / q.
// Used in training only.
class AuxHeadImpl : public torch::nn::Module {
 public:
  explicit AuxHeadImpl(AuxHeadOptions options);
  PosePrediction forward(const torch::Tensor& x);  // [N, C, H, W] -> [N, 3], [N, 4]

  AuxHeadOptions options;
  ConvBnRelu conv{nullptr};
  torch::nn::Linear fc{nullptr};
  torch::nn::Dropout dropout{nullptr};
  torch::nn::Linear fc_position{nullptr};
  torch::nn::Linear fc_orientation{nullptr};
};
TORCH_MODULE(AuxHead);

struct PoseNetOptions {
  TORCH_ARG(double, width_multiplier) = 1.0;
  TORCH_ARG(int64_t, input_height) = 224;
  TORCH_ARG(int64_t, input_width) = 224;
  TORCH_ARG(int64_t, input_channels) = 3;
  // InputQuantization of the int8 input: real = input_scale * (q - input_zero_point).
  TORCH_ARG(double, input_scale) = 1.0;
  TORCH_ARG(int64_t, input_zero_point) = 0;
  TORCH_ARG(HeadKind, head) = HeadKind::kFc;
  TORCH_ARG(FcHeadOptions, fc_head);      // kFc
  TORCH_ARG(LstmHeadOptions, lstm_head);  // kLstm
  TORCH_ARG(bool, aux_heads) = false;
  // Activations in channels-last memory (NHWC strides, the frames' own order): oneDNN's faster
  // path on the CPU (docs/training.md, "Speed"). The values are the same up to float rounding.
  TORCH_ARG(bool, channels_last) = true;
};

struct PoseNetOutput {
  PosePrediction pose;              // [B, L, 3], [B, L, 4]
  std::vector<PosePrediction> aux;  // inception4a, inception4d: [B, L, ...]; training mode only
};

class PoseNetImpl : public torch::nn::Module {
 public:
  explicit PoseNetImpl(PoseNetOptions options);
  // frames: int8 [B, L, H, W, C] or [B, H, W, C], H, W, C as in the options.
  PoseNetOutput forward(const torch::Tensor& frames);

  // real = scale * (q - zero_point), float: [B, L, H, W, C] -> [B * L, C, H, W], in channels-last
  // memory (no copy: the frames' order) or NCHW as the options say; every layer keeps it.
  torch::Tensor Dequantize(const torch::Tensor& frames) const;

  // The main head on backbone features [B, L, C]: [B, L, 3] positions in metres (the position
  // frame applied) and [B, L, 4] quaternions. forward() ends with it; callers that compute the
  // features once (the predictor) use it directly.
  PosePrediction Head(const torch::Tensor& features);

  // Multiply-adds of one frame at the configured input size (backbone and main head).
  int64_t MultiplyAdds();

  // The regressors predict positions in a frame fitted to the training set: position =
  // position_offset + position_scale * regressor output. With offset = mean training position
  // and scale = their RMS distance to it, the regressors' targets are O(1) whatever the scene's
  // size (metres indoors, hundreds outdoors), so Adam's steps fit every scene. An exact
  // reparameterisation: the exporter folds it into the regressor's weights and bias.
  void SetPositionFrame(const torch::Tensor& offset, double scale);
  torch::Tensor position_offset;  // buffer [3], metres (default 0)
  torch::Tensor position_scale;   // buffer [1] (default 1)

  PoseNetOptions options;
  GoogLeNetBackbone backbone{nullptr};
  FcHead fc_head{nullptr};      // kFc
  LstmHead lstm_head{nullptr};  // kLstm
  AuxHead aux1{nullptr};        // at inception4a, when aux_heads
  AuxHead aux2{nullptr};        // at inception4d
};
TORCH_MODULE(PoseNet);

}  // namespace kestrel::model

#endif  // KESTREL_TRAINER_MODEL_POSENET_H_
