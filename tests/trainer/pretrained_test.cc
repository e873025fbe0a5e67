// Pretrained import from the small ONNX files of tests/fixtures/make_googlenet_onnx.py: the
// imported backbone must compute the features PyTorch computed for the same int8 frame.
#include <gtest/gtest.h>

#include <cstdlib>
#include <fstream>

#include <torch/torch.h>
#include <nlohmann/json.hpp>

#include "trainer/model/posenet.h"
#include "trainer/model/pretrained.h"

namespace kestrel::model {
namespace {

std::string Fixture(const std::string& name) {
  const char* source = std::getenv("KESTREL_SOURCE_DIR");
  return std::string(source ? source : ".") + "/tests/fixtures/" + name;
}

struct Expected {
  PoseNetOptions options;
  std::vector<float> features;
};

Expected ReadExpected() {
  std::ifstream in(Fixture("googlenet_w0.125_64_features.json"));
  EXPECT_TRUE(in.good()) << "run tests/fixtures/make_googlenet_onnx.py";
  const nlohmann::json j = nlohmann::json::parse(in);
  Expected e;
  const int64_t size = j.at("input_size").get<int64_t>();
  e.options = PoseNetOptions()
                  .width_multiplier(j.at("width_multiplier").get<double>())
                  .input_height(size)
                  .input_width(size)
                  .input_scale(j.at("input_scale").get<double>())
                  .input_zero_point(j.at("input_zero_point").get<int64_t>());
  e.features = j.at("features").get<std::vector<float>>();
  return e;
}

// The script's frame: q = ((7 y + 3 x + 11 c) mod 256) - 128, NHWC.
torch::Tensor FixedFrame(int64_t size) {
  const torch::Tensor y = torch::arange(size).view({size, 1, 1});
  const torch::Tensor x = torch::arange(size).view({1, size, 1});
  const torch::Tensor c = torch::arange(3).view({1, 1, 3});
  return ((7 * y + 3 * x + 11 * c) % 256 - 128).to(torch::kChar).unsqueeze(0);
}

torch::Tensor Features(PoseNet& net, const torch::Tensor& frame) {
  torch::NoGradGuard no_grad;
  net->eval();
  return net->backbone->forward(net->Dequantize(frame.unsqueeze(1))).features[0];
}

class PretrainedTest : public ::testing::TestWithParam<const char*> {};

TEST_P(PretrainedTest, ImportedBackboneComputesPyTorchsFeatures) {
  const Expected expected = ReadExpected();
  PoseNet net(expected.options);
  const torch::Tensor before = Features(net, FixedFrame(expected.options.input_height()));
  PretrainedOptions options;
  options.path = Fixture(std::string("googlenet_w0.125_64_") + GetParam() + ".onnx");
  const PretrainedReport report = LoadPretrainedBackbone(net->backbone, options, InputNormalisation{});
  EXPECT_EQ(report.convolutions, 57);
  EXPECT_EQ(report.batch_norms, std::string(GetParam()) == "bn" ? 57 : 0);

  const torch::Tensor features = Features(net, FixedFrame(expected.options.input_height()));
  const torch::Tensor want = torch::tensor(expected.features);
  ASSERT_EQ(features.sizes(), want.sizes());
  EXPECT_GT(want.abs().max().item<float>(), 1.0f);  // the fixture is not all zeros
  EXPECT_FALSE(torch::allclose(before, want, 1e-2, 1e-2));
  const float worst = (features - want).abs().max().item<float>();
  EXPECT_LT(worst, 1e-4f * want.abs().max().item<float>()) << "largest difference " << worst;
}

INSTANTIATE_TEST_SUITE_P(WithAndWithoutBatchNorm, PretrainedTest, ::testing::Values("bn", "folded"));

TEST(PretrainedImportTest, ShapeMismatchNamesBothLayers) {
  PoseNet net(ReadExpected().options.width_multiplier(0.25));
  PretrainedOptions options;
  options.path = Fixture("googlenet_w0.125_64_bn.onnx");
  try {
    LoadPretrainedBackbone(net->backbone, options, InputNormalisation{});
    FAIL() << "a width-0.25 backbone accepted width-0.125 weights";
  } catch (const std::runtime_error& e) {
    const std::string message = e.what();
    EXPECT_NE(message.find("/conv1/conv/Conv"), std::string::npos) << message;
    EXPECT_NE(message.find("backbone conv 'conv1'"), std::string::npos) << message;
    EXPECT_NE(message.find("[16, 3, 7, 7]"), std::string::npos) << message;
  }
}

TEST(PretrainedImportTest, MissingFileAndUnknownFormatAreErrors) {
  PoseNet net(ReadExpected().options);
  PretrainedOptions options;
  options.path = Fixture("no_such_file.onnx");
  EXPECT_THROW(LoadPretrainedBackbone(net->backbone, options, InputNormalisation{}), std::runtime_error);
  options.path = Fixture("googlenet_w0.125_64_features.json");
  EXPECT_THROW(LoadPretrainedBackbone(net->backbone, options, InputNormalisation{}), std::runtime_error);
}

// conv1 absorbs a different input normalisation: fed n, the adapted network's first stage must
// equal the file's network fed n' = (std n + mean - mean') / std' (BGR), away from the border
// where zero padding differs.
TEST(PretrainedImportTest, FirstConvAbsorbsTheFilesNormalisation) {
  const Expected expected = ReadExpected();
  InputNormalisation file;
  file.mean = {0.40f, 0.50f, 0.60f};  // in the file's channel order (BGR)
  file.std_dev = {0.20f, 0.25f, 0.30f};
  file.order = ChannelOrder::kBgr;
  InputNormalisation fed;
  fed.mean = {0.485f, 0.456f, 0.406f};
  fed.std_dev = {0.229f, 0.224f, 0.225f};

  PretrainedOptions options;
  options.path = Fixture("googlenet_w0.125_64_bn.onnx");
  PoseNet reference(expected.options);
  LoadPretrainedBackbone(reference->backbone, options, InputNormalisation{});  // fed exactly what it expects
  options.file_normalisation = file;
  PoseNet adapted(expected.options);
  LoadPretrainedBackbone(adapted->backbone, options, fed);

  torch::manual_seed(11);
  const torch::Tensor pixels = torch::rand({1, 3, 64, 64});  // p / 255, RGB
  const torch::Tensor mean = torch::tensor(std::vector<float>(fed.mean.begin(), fed.mean.end())).view({1, 3, 1, 1});
  const torch::Tensor std_dev =
      torch::tensor(std::vector<float>(fed.std_dev.begin(), fed.std_dev.end())).view({1, 3, 1, 1});
  const torch::Tensor n = (pixels - mean) / std_dev;
  const torch::Tensor bgr = pixels.flip({1});
  const torch::Tensor file_mean =
      torch::tensor(std::vector<float>(file.mean.begin(), file.mean.end())).view({1, 3, 1, 1});
  const torch::Tensor file_std =
      torch::tensor(std::vector<float>(file.std_dev.begin(), file.std_dev.end())).view({1, 3, 1, 1});
  const torch::Tensor n_file = (bgr - file_mean) / file_std;

  torch::NoGradGuard no_grad;
  reference->eval();
  adapted->eval();
  const auto conv1 = [](PoseNet& net) { return net->backbone->named_convs().front().second; };
  const torch::Tensor want = conv1(reference)->forward(n_file);
  const torch::Tensor got = conv1(adapted)->forward(n);
  // conv1 is 7x7 / 2 with padding 3: outputs 2..29 of 32 see no padding.
  const auto interior = [](const torch::Tensor& t) { return t.slice(2, 2, 30).slice(3, 2, 30); };
  const float scale = interior(want).abs().max().item<float>();
  EXPECT_GT(scale, 0.1f);
  EXPECT_LT((interior(got) - interior(want)).abs().max().item<float>(), 1e-4f * scale);
}

}  // namespace
}  // namespace kestrel::model
