// The libtorch network: its size at full scale, its shapes, the dequantizing input and the LSTM
// cell's gate order that the exporter relies on.
#include <gtest/gtest.h>

#include <torch/torch.h>

#include "trainer/model/network_size.h"
#include "trainer/model/posenet.h"

namespace kestrel::model {
namespace {

PoseNetOptions SmallOptions(HeadKind head) {
  return PoseNetOptions()
      .width_multiplier(0.125)
      .input_height(64)
      .input_width(48)
      .head(head)
      .fc_head(FcHeadOptions().fc_features(32))
      .lstm_head(LstmHeadOptions().hidden(16))
      .input_scale(0.05)
      .input_zero_point(-3);
}

torch::Tensor RandomFrames(int64_t batch, int64_t length, const PoseNetOptions& o) {
  torch::manual_seed(3);
  return torch::randint(-128, 128, {batch, length, o.input_height(), o.input_width(), o.input_channels()},
                        torch::kChar);
}

int64_t ParameterCount(torch::nn::Module& module) {
  int64_t count = 0;
  for (const auto& p : module.parameters()) count += p.numel();
  return count;
}

TEST(PoseNetTest, FullSizeIsGoogLeNetAt150GigaMultiplyAdds) {
  PoseNet net(PoseNetOptions{});  // 224 x 224, width 1, PoseNet head
  const double macs = static_cast<double>(net->MultiplyAdds());
  RecordProperty("multiply_adds", std::to_string(net->MultiplyAdds()));
  EXPECT_NEAR(macs, 1.50e9, 0.01 * 1.50e9);
  // torchvision's googlenet without its classifier and aux heads: 5,599,904 parameters.
  EXPECT_EQ(ParameterCount(*net->backbone), 5599904);
  EXPECT_EQ(net->backbone->feature_channels(), 1024);
  EXPECT_EQ(net->backbone->aux_source_channels(), (std::vector<int64_t>{512, 528}));
}

// network_size.h counts what libtorch builds, before it is built (the size bounds of train and
// testmodel rest on it).
TEST(PoseNetTest, NetworkSizeCountsTheParametersLibtorchBuilds) {
  const NetworkSize full = EstimateBackbone(GoogLeNetStages(1.0), 3, 224, 224);
  EXPECT_EQ(full.parameters, 5599904.0);
  EXPECT_EQ(full.largest_activation_name, "conv1");
  EXPECT_EQ(full.largest_activation, 64.0 * 112 * 112);
  for (const HeadKind head : {HeadKind::kFc, HeadKind::kLstm}) {
    const PoseNetOptions o = SmallOptions(head);
    PoseNet net(o);
    NetworkSize size = EstimateBackbone(GoogLeNetStages(o.width_multiplier()), int(o.input_channels()),
                                        int(o.input_height()), int(o.input_width()));
    const double features = GoogLeNetFeatureChannels(o.width_multiplier());
    if (head == HeadKind::kFc) {
      AddFcHead(features, double(o.fc_head().fc_features()), &size);
    } else {
      AddLstmHead(features, double(o.lstm_head().hidden()), &size);
    }
    EXPECT_EQ(size.parameters, double(ParameterCount(*net))) << ToString(head);
    EXPECT_EQ(size.problem, "");
  }
  EXPECT_NE(EstimateBackbone(GoogLeNetStages(1.0), 3, 8, 8).problem, "");
}

TEST(PoseNetTest, ParameterNamesFollowTorchvision) {
  PoseNet net(SmallOptions(HeadKind::kFc));
  const auto params = net->backbone->named_parameters();
  for (const char* name : {"conv1.conv.weight", "conv3.bn.weight", "inception3a.branch2.1.conv.weight",
                           "inception4d.branch4.1.bn.bias", "inception5b.branch3.0.conv.weight"}) {
    EXPECT_NE(params.find(name), nullptr) << name;
  }
  EXPECT_NE(net->backbone->named_buffers().find("inception4e.branch1.bn.running_var"), nullptr);
  EXPECT_EQ(net->backbone->named_convs().size(), 57u);  // 3 stem convs + 9 blocks x 6
}

TEST(PoseNetTest, DequantizesInt8NhwcToFloatNchw) {
  PoseNet net(SmallOptions(HeadKind::kFc));
  const torch::Tensor frames = RandomFrames(2, 1, net->options);
  const torch::Tensor x = net->Dequantize(frames);
  ASSERT_EQ(x.sizes(), (std::vector<int64_t>{2, 3, 64, 48}));
  // Sample 1, channel 2, row 5, column 7.
  const int q = frames[1][0][5][7][2].item<int>();
  EXPECT_FLOAT_EQ(x[1][2][5][7].item<float>(), static_cast<float>(0.05 * (q + 3)));
}

// Channels-last (the default) and NCHW are two memory orders of one network: the input is the
// frames' memory itself, every stage keeps the order, and outputs and gradients agree to float
// rounding. That is 1e-3 relative for the gradients: BatchNorm over 6 frames of a random network
// amplifies rounding (some BatchNorm weights' gradients differ by 1.1e-4; a layout mistake moves
// them by their whole size).
TEST(PoseNetTest, ChannelsLastRunsTheSameNetworkAsNchw) {
  const PoseNetOptions options = SmallOptions(HeadKind::kLstm).aux_heads(true);
  torch::manual_seed(5);
  PoseNet fast(options);
  torch::manual_seed(5);
  PoseNet plain(PoseNetOptions(options).channels_last(false));
  const torch::Tensor frames = RandomFrames(2, 3, options);

  const torch::Tensor x = fast->Dequantize(frames);
  EXPECT_TRUE(x.is_contiguous(torch::MemoryFormat::ChannelsLast));
  EXPECT_FALSE(x.is_contiguous());
  EXPECT_TRUE(plain->Dequantize(frames).is_contiguous());
  EXPECT_TRUE(torch::equal(x, plain->Dequantize(frames)));
  torch::Tensor y = x;
  const auto& stages = fast->backbone->stages();
  for (size_t i = 0; i < stages.size(); ++i) {
    torch::nn::AnyModule module = stages[i].module;  // shares the module
    y = module.forward(y);
    EXPECT_TRUE(y.is_contiguous(torch::MemoryFormat::ChannelsLast)) << "stage " << i;
  }

  fast->train();
  plain->train();
  auto loss = [&](PoseNet& net) {
    const PoseNetOutput out = net->forward(frames);
    torch::Tensor total = out.pose.position.square().sum() + out.pose.orientation.square().sum();
    for (const PosePrediction& aux : out.aux)
      total = total + aux.position.square().sum() + aux.orientation.square().sum();
    total.backward();
    return total.item<double>();
  };
  // Dropout draws its masks in the same order in both.
  torch::manual_seed(9);
  const double fast_loss = loss(fast);
  torch::manual_seed(9);
  const double plain_loss = loss(plain);
  EXPECT_NEAR(fast_loss, plain_loss, 1e-4 * std::abs(plain_loss));
  auto plain_parameters = plain->named_parameters();
  for (const auto& p : fast->named_parameters()) {
    const torch::Tensor& want = plain_parameters[p.key()].grad();
    const double difference = (p.value().grad() - want).norm().item<double>();
    EXPECT_LE(difference, 1e-3 * want.norm().item<double>() + 1e-7) << p.key();
  }
}

TEST(PoseNetTest, RejectsFramesOfTheWrongTypeOrSize) {
  PoseNet net(SmallOptions(HeadKind::kFc));
  net->eval();
  EXPECT_THROW(net->forward(torch::zeros({1, 64, 48, 3}, torch::kFloat)), c10::Error);
  try {
    net->forward(torch::zeros({1, 48, 64, 3}, torch::kChar));
    FAIL() << "no error for a transposed frame";
  } catch (const c10::Error& e) {
    EXPECT_NE(std::string(e.what()).find("64x48x3"), std::string::npos) << e.what();
  }
}

TEST(PoseNetTest, FcHeadPredictsEveryFrameOnItsOwn) {
  PoseNet net(SmallOptions(HeadKind::kFc));
  net->eval();
  torch::NoGradGuard no_grad;
  const torch::Tensor frames = RandomFrames(2, 3, net->options);
  const PoseNetOutput out = net->forward(frames);
  ASSERT_EQ(out.pose.position.sizes(), (std::vector<int64_t>{2, 3, 3}));
  ASSERT_EQ(out.pose.orientation.sizes(), (std::vector<int64_t>{2, 3, 4}));
  EXPECT_TRUE(out.aux.empty());
  const PoseNetOutput single = net->forward(frames[1][2].unsqueeze(0));  // [1, H, W, C]
  EXPECT_TRUE(torch::allclose(single.pose.position[0][0], out.pose.position[1][2], 1e-4, 1e-5));
}

TEST(PoseNetTest, AuxHeadsRunInTrainingOnly) {
  PoseNet net(SmallOptions(HeadKind::kLstm).aux_heads(true));
  const torch::Tensor frames = RandomFrames(2, 3, net->options);
  net->train();
  const PoseNetOutput train = net->forward(frames);
  ASSERT_EQ(train.aux.size(), 2u);
  for (const PosePrediction& aux : train.aux) {
    EXPECT_EQ(aux.position.sizes(), (std::vector<int64_t>{2, 3, 3}));
    EXPECT_EQ(aux.orientation.sizes(), (std::vector<int64_t>{2, 3, 4}));
  }
  net->eval();
  EXPECT_TRUE(net->forward(frames).aux.empty());
}

// The exporter maps torch::nn::LSTMCell onto the runtime's cell by this gate order: rows
// [0, H) input, [H, 2H) forget, [2H, 3H) cell candidate, [3H, 4H) output gate.
TEST(PoseNetTest, LstmHeadIsTwoCellsWithInputForgetCellOutputGates) {
  PoseNetOptions options = SmallOptions(HeadKind::kLstm);
  options.lstm_head().dropout(0);
  PoseNet net(options);
  net->eval();
  torch::NoGradGuard no_grad;
  torch::manual_seed(5);
  const int64_t steps = 4;
  const torch::Tensor features = torch::randn({2, steps, net->backbone->feature_channels()});
  const PosePrediction out = net->lstm_head->forward(features);
  ASSERT_EQ(out.position.sizes(), (std::vector<int64_t>{2, steps, 3}));

  const torch::nn::LSTMCell& cell = net->lstm_head->position_cell;
  const int64_t hidden = net->options.lstm_head().hidden();
  torch::Tensor h = torch::zeros({2, hidden});
  torch::Tensor c = torch::zeros({2, hidden});
  for (int64_t t = 0; t < steps; ++t) {
    const torch::Tensor gates = torch::matmul(features.select(1, t), cell->weight_ih.t()) + cell->bias_ih +
                                torch::matmul(h, cell->weight_hh.t()) + cell->bias_hh;
    const auto g = gates.chunk(4, 1);
    c = torch::sigmoid(g[1]) * c + torch::sigmoid(g[0]) * torch::tanh(g[2]);
    h = torch::sigmoid(g[3]) * torch::tanh(c);
    const torch::Tensor position = net->lstm_head->fc_position->forward(h);
    EXPECT_TRUE(torch::allclose(position, out.position.select(1, t), 1e-5, 1e-6)) << "step " << t;
  }
}

TEST(PoseNetTest, SmallConfigurationCountsItsMultiplyAdds) {
  PoseNet net(SmallOptions(HeadKind::kLstm));
  // The LSTM head per frame: two cells of 4H (C + H) plus the regressors H * 7.
  const int64_t c = net->backbone->feature_channels();
  const int64_t h = 16;
  EXPECT_EQ(net->lstm_head->MultiplyAdds(), 2 * 4 * h * (c + h) + h * 7);
  EXPECT_GT(net->MultiplyAdds(), net->lstm_head->MultiplyAdds());
}

}  // namespace
}  // namespace kestrel::model
