// Pretrained import from the small files of tests/fixtures/: ONNX (make_googlenet_onnx.py), where
// the imported backbone must compute the features PyTorch computed for the same int8 frame, and
// BVLC Caffe (make_bvlc_googlenet_caffe.py), where every blob must land where pretrained.h says.
#include <gtest/gtest.h>

#include <cstdlib>
#include <fstream>

#include <torch/torch.h>
#include <nlohmann/json.hpp>
#include <opencv2/dnn.hpp>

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

// BVLC's layout (tests/fixtures/make_bvlc_googlenet_caffe.py, width 0.0625): convs with biases
// and no BatchNorm, LRN, 5x5 branches.
class CaffeImportTest : public ::testing::Test {
 protected:
  CaffeImportTest() : net_(PoseNetOptions().width_multiplier(0.0625).input_height(64).input_width(64)) {
    options_.path = Fixture("bvlc_googlenet_w0.0625.caffemodel");
    options_.prototxt = Fixture("bvlc_googlenet_w0.0625.prototxt");
    file_ = cv::dnn::readNetFromCaffe(options_.prototxt, options_.path);
  }
  // A blob of the file as a tensor.
  torch::Tensor FileBlob(const std::string& layer, int index) {
    const cv::Mat m = file_.getLayer(file_.getLayerId(layer))->blobs.at(index);
    return torch::from_blob(const_cast<float*>(m.ptr<float>()), std::vector<int64_t>(m.size.p, m.size.p + m.dims),
                            torch::kFloat)
        .clone();
  }
  ConvBnRelu Conv(const std::string& name) {
    for (auto& [conv_name, conv] : net_->backbone->named_convs()) {
      if (conv_name == name) return conv;
    }
    throw std::logic_error("no conv " + name);
  }

  PoseNet net_;
  PretrainedOptions options_;
  cv::dnn::Net file_;
};

TEST_F(CaffeImportTest, FiveByFiveBranchesAreRejectedByName) {
  try {
    LoadPretrainedBackbone(net_->backbone, options_, InputNormalisation{});
    FAIL() << "5x5 kernels accepted without crop_5x5";
  } catch (const std::runtime_error& e) {
    const std::string message = e.what();
    EXPECT_NE(message.find("'inception_3a/5x5' has a 5x5 kernel"), std::string::npos) << message;
    EXPECT_NE(message.find("'inception3a.branch3.1'"), std::string::npos) << message;
  }
}

TEST_F(CaffeImportTest, MapsEveryConvolutionWithBiasIntoBatchNorm) {
  options_.crop_5x5 = true;
  options_.file_normalisation = InputNormalisation{};  // fed what it expects: conv1 copied as is
  const PretrainedReport report = LoadPretrainedBackbone(net_->backbone, options_, InputNormalisation{});
  EXPECT_EQ(report.convolutions, 57);
  EXPECT_EQ(report.batch_norms, 0);
  EXPECT_EQ(report.notes.size(), 3u);  // LRN dropped, BN folded, 5x5 cropped

  torch::NoGradGuard no_grad;
  const std::vector<std::pair<std::string, std::string>> pairs = {{"conv1/7x7_s2", "conv1"},
                                                                  {"conv2/3x3", "conv3"},
                                                                  {"inception_4d/3x3_reduce", "inception4d.branch2.0"},
                                                                  {"inception_5b/pool_proj", "inception5b.branch4.1"}};
  for (const auto& [file_name, name] : pairs) {
    const ConvBnRelu conv = Conv(name);
    EXPECT_TRUE(torch::equal(conv->conv->weight, FileBlob(file_name, 0))) << name;
    EXPECT_TRUE(torch::equal(conv->bn->bias, FileBlob(file_name, 1).flatten())) << name;
    EXPECT_TRUE(
        torch::allclose(conv->bn->running_var + conv->bn->options.eps(), torch::ones_like(conv->bn->running_var)));
    EXPECT_TRUE(torch::equal(conv->bn->running_mean, torch::zeros_like(conv->bn->running_mean)));
  }
  const torch::Tensor five = FileBlob("inception_3a/5x5", 0);
  EXPECT_TRUE(torch::equal(Conv("inception3a.branch3.1")->conv->weight, five.slice(2, 1, 4).slice(3, 1, 4)));

  // In eval mode conv + BN now computes the file's conv + bias.
  net_->eval();
  torch::manual_seed(2);
  const torch::Tensor x = torch::randn({1, 3, 32, 32});
  const torch::Tensor want =
      torch::relu(torch::conv2d(x, FileBlob("conv1/7x7_s2", 0), FileBlob("conv1/7x7_s2", 1).flatten(), 2, 3));
  EXPECT_TRUE(torch::allclose(Conv("conv1")->forward(x), want, 1e-4, 1e-5));
}

TEST_F(CaffeImportTest, FirstConvTakesBvlcInputFromImageNetNormalisedRgb) {
  options_.crop_5x5 = true;  // the file's normalisation: BVLC's default
  InputNormalisation fed;
  fed.mean = {0.485f, 0.456f, 0.406f};
  fed.std_dev = {0.229f, 0.224f, 0.225f};
  LoadPretrainedBackbone(net_->backbone, options_, fed);
  // BVLC sees p - m in BGR order (p in 0..255); fed n = (p / 255 - mean) / std in RGB.
  const torch::Tensor w = FileBlob("conv1/7x7_s2", 0);
  const torch::Tensor b = FileBlob("conv1/7x7_s2", 1).flatten();
  const float bvlc_mean[3] = {104, 117, 123};  // B, G, R
  torch::Tensor want_w = torch::zeros_like(w);
  torch::Tensor offset = torch::zeros_like(b);
  for (int c = 0; c < 3; ++c) {  // our RGB channel c is BVLC's channel 2 - c
    const torch::Tensor file_w = w.select(1, 2 - c);
    want_w.select(1, c).copy_(file_w * (255.0f * fed.std_dev[c]));
    offset += file_w.sum({1, 2}) * (255.0f * fed.mean[c] - bvlc_mean[2 - c]);
  }
  const ConvBnRelu conv1 = Conv("conv1");
  EXPECT_TRUE(torch::allclose(conv1->conv->weight, want_w, 1e-5, 1e-6));
  EXPECT_TRUE(torch::allclose(conv1->bn->bias, b + offset, 1e-4, 1e-4));
}

}  // namespace
}  // namespace kestrel::model
