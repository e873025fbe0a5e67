// The ONNX export (trainer/onnx/onnx_export.h) on tiny test models, through the benchmark's own
// peer runners: the float file, run by OpenCV dnn and by libtorch, is the real-valued network that
// Kestrel's int8 model quantizes; the QDQ file carries Kestrel's scales and zero points, is valid
// ONNX, and runs in ONNX Runtime with every convolution fused into an int8 kernel (when
// bench/peers/node_modules holds onnxruntime-node; skipped otherwise).
#include <gtest/gtest.h>
#include <onnx/checker.h>
#include <onnx/onnx_pb.h>
#include <onnx/shape_inference/implementation.h>

#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <opencv2/dnn.hpp>
#include <string>
#include <vector>

#include "bench/peers/kestrel_peer.h"
#include "bench/peers/opencv_peer.h"
#include "bench/peers/ort_peer.h"
#include "bench/peers/torch_peer.h"
#include "kestrel/kernels/reference.h"
#include "kestrel/model.h"
#include "tests/support/command.h"
#include "trainer/data/bgr_frame.h"
#include "trainer/data/camera_frames.h"
#include "trainer/model_file/input_spec.h"
#include "trainer/model_file/model_builder.h"
#include "trainer/model_file/model_file.h"
#include "trainer/model_file/random_model.h"
#include "trainer/onnx/onnx_export.h"

namespace kestrel {
namespace {

using onnx_export::OnnxFlavour;
using peers::Tensor;

struct TinyModel {
  std::string path;
  std::vector<uint8_t> bytes;
};

TinyModel MakeTinyModel(model_file::RandomModelHead head) {
  model_file::RandomModelOptions options;
  options.arch = model_file::RandomModelArch::kTiny;
  options.head = head;
  options.input_size = 48;
  options.seed = 11;
  options.progress = false;
  TinyModel tiny;
  tiny.bytes = model_file::GenerateRandomModel(options);
  tiny.path = test_support::ProcessTempPath(head == model_file::RandomModelHead::kLstm ? "tiny_lstm.kestrel"
                                                                                       : "tiny_fc.kestrel");
  model_file::WriteFileAtomically(tiny.path, tiny.bytes);
  return tiny;
}

std::string WriteOnnx(const TinyModel& tiny, OnnxFlavour flavour, const std::string& name,
                      const onnx_export::OnnxOptions& options = onnx_export::OnnxOptions()) {
  const std::string path = test_support::ProcessTempPath(name);
  onnx_export::WriteOnnx(tiny.bytes, flavour, path, options);
  return path;
}

std::vector<int8_t> FirstFrameInput(const std::string& model_path) {
  const data::CameraFrames frames = data::LoadCameraFrames("", 1);
  return peers::KestrelInputTensor(model_path, data::BgrFrame(frames.images.at(0)));
}

double MaxAbs(const std::vector<float>& v) {
  double m = 0;
  for (const float x : v) m = std::max(m, std::abs(double(x)));
  return m;
}

double MaxAbsDifference(const Tensor& a, const Tensor& b) {
  EXPECT_EQ(a.values.size(), b.values.size());
  double m = 0;
  for (size_t i = 0; i < std::min(a.values.size(), b.values.size()); ++i) {
    m = std::max(m, std::abs(double(a.values[i]) - b.values[i]));
  }
  return m;
}

double OrientationDegrees(const Tensor& a, const Tensor& b) {
  double dot = 0;
  for (size_t i = 3; i < 7; ++i) dot += double(a.values[i]) * b.values[i];
  return 2.0 * std::acos(std::min(1.0, std::abs(dot))) * 180.0 / M_PI;
}

onnx::ModelProto ReadOnnx(const std::string& path) {
  onnx::ModelProto model;
  std::ifstream in(path, std::ios::binary);
  EXPECT_TRUE(model.ParseFromIstream(&in)) << path;
  return model;
}

class OnnxExportTest : public testing::TestWithParam<model_file::RandomModelHead> {};

INSTANTIATE_TEST_SUITE_P(Heads, OnnxExportTest,
                         testing::Values(model_file::RandomModelHead::kFullyConnected,
                                         model_file::RandomModelHead::kLstm),
                         [](const auto& info) {
                           return info.param == model_file::RandomModelHead::kLstm ? "lstm" : "fc";
                         });

// The first convolution sees exactly the input's real values, so the float network's conv1 is
// the exact real result and Kestrel's int8 conv1 is its rounding: within one LSB (after the int8
// range's clamp). This pins the weight layout (OHWI -> OIHW), pads, strides and the bias.
TEST_P(OnnxExportTest, FloatFirstConvolutionIsKestrelsWithinOneLsb) {
  const TinyModel tiny = MakeTinyModel(GetParam());
  const std::string path = WriteOnnx(tiny, OnnxFlavour::kFloat, "first_conv_float.onnx");
  peers::KestrelPeer kestrel(tiny.path, kernels::KernelChoice::kAuto, 1, FirstFrameInput(tiny.path));
  const Model& model = kestrel.model();
  const peers::PeerInput input = peers::MakePeerInput(model, FirstFrameInput(tiny.path));

  cv::dnn::Net net = cv::dnn::readNetFromONNX(path);
  const std::vector<int> dims(input.image.dims.begin(), input.image.dims.end());
  net.setInput(cv::Mat(4, dims.data(), CV_32F, const_cast<float*>(input.image.values.data())), "input");
  for (const auto& [name, state] : input.state) {
    net.setInput(cv::Mat(1, int(state.values.size()), CV_32F, const_cast<float*>(state.values.data())), name);
  }
  const cv::Mat conv1 = net.forward("onnx_node!conv1:relu");  // OpenCV names layers after ONNX nodes

  const int32_t conv1_tensor = model.op(Stage::kBackbone, 0).outputs()->Get(0);
  const std::vector<int8_t> ours = kestrel.Int8Tensors().at(conv1_tensor);
  ASSERT_EQ(conv1.total(), ours.size());
  const fb::Tensor& t = model.tensor(conv1_tensor);
  const float scale = t.quantization()->scale()->Get(0);
  const int32_t zero_point = t.quantization()->zero_point()->Get(0);
  const float lo = scale * float(-128 - zero_point), hi = scale * float(127 - zero_point);
  double worst = 0;
  for (size_t i = 0; i < ours.size(); ++i) {
    const double real = std::clamp(conv1.ptr<float>()[i], lo, hi);
    worst = std::max(worst, std::abs(real - double(scale) * (ours[i] - zero_point)) / scale);
  }
  EXPECT_LE(worst, 1.0) << "LSB";
}

// End to end the int8 model is the float network plus quantization noise; the float peers agree
// with each other to float rounding.
TEST_P(OnnxExportTest, FloatOnnxInOpenCvIsTheNetworkKestrelQuantizes) {
  const TinyModel tiny = MakeTinyModel(GetParam());
  const std::string path = WriteOnnx(tiny, OnnxFlavour::kFloat, "end_to_end_float.onnx");
  const std::vector<int8_t> q = FirstFrameInput(tiny.path);
  peers::KestrelPeer kestrel(tiny.path, kernels::KernelChoice::kAuto, 1, q);
  const peers::PeerInput input = peers::MakePeerInput(kestrel.model(), q);
  peers::OpenCvPeer opencv("opencv", path, 1, input);
  peers::TorchPeer torch(kestrel.model(), 1, input);
  const peers::Tensors ours = kestrel.Outputs(), cv = opencv.Outputs(), lt = torch.Outputs();

  for (const char* name : {"pose", "feature"}) {
    ASSERT_TRUE(cv.count(name)) << name;
    ASSERT_TRUE(lt.count(name)) << name;
    const double scale = MaxAbs(cv.at(name).values);
    EXPECT_LE(MaxAbsDifference(lt.at(name), cv.at(name)), 1e-4 * scale) << name << ": OpenCV vs libtorch";
    EXPECT_LE(MaxAbsDifference(ours.at(name), cv.at(name)), 0.05 * scale) << name << ": Kestrel int8 vs float";
  }
  EXPECT_LE(OrientationDegrees(ours.at("pose"), cv.at("pose")), 5.0);
  if (GetParam() == model_file::RandomModelHead::kLstm) {
    for (const auto& [name, value] : cv) {
      if (name == "pose" || name == "feature") continue;
      ASSERT_TRUE(lt.count(name)) << name;
      EXPECT_LE(MaxAbsDifference(lt.at(name), value), 1e-4 * std::max(1.0, MaxAbs(value.values))) << name;
    }
  }
}

// The QDQ file is valid ONNX (checker with shape inference) and carries Kestrel's quantization:
// every int8 activation's QuantizeLinear has the tensor's scale and zero point, every conv's
// filter is int8 with the per-channel scales of the model file.
TEST_P(OnnxExportTest, QdqOnnxIsValidAndCarriesKestrelsQuantization) {
  const TinyModel tiny = MakeTinyModel(GetParam());
  model_file::AlignedBytes aligned(tiny.bytes);
  Model model;
  ASSERT_TRUE(model.Load(aligned.data(), aligned.size()).ok());
  const std::vector<std::string> names = onnx_export::OnnxTensorNames(model);
  onnx_export::OnnxOptions with_probes;
  with_probes.probe_activations = true;
  for (const auto& [file, options] : std::vector<std::pair<std::string, onnx_export::OnnxOptions>>{
           {"valid_qdq.onnx", onnx_export::OnnxOptions()}, {"valid_qdq_probes.onnx", with_probes}}) {
    onnx::ModelProto onnx_model = ReadOnnx(WriteOnnx(tiny, OnnxFlavour::kQdq, file, options));
    EXPECT_NO_THROW(onnx::checker::check_model(onnx_model)) << file;
    EXPECT_NO_THROW(onnx::shape_inference::InferShapes(onnx_model)) << file;

    std::map<std::string, const onnx::TensorProto*> initializers;
    for (const auto& init : onnx_model.graph().initializer()) initializers[init.name()] = &init;
    auto floats = [&](const std::string& name) {
      const onnx::TensorProto& t = *initializers.at(name);
      std::vector<float> v(t.raw_data().size() / 4);
      std::memcpy(v.data(), t.raw_data().data(), t.raw_data().size());
      return v;
    };
    int quantized = 0;
    for (int32_t i = 0; i < model.tensor_count(); ++i) {
      const fb::Tensor& t = model.tensor(i);
      if (t.type() != fb::ElementType::INT8) continue;
      const std::string& name = names[size_t(i)];
      if (model.constant_data(i) != nullptr) {
        if (t.shape()->size() != 4) continue;  // conv filters; FC and LSTM rows are split per gate
        ASSERT_TRUE(initializers.count(name + ":int8")) << name;
        EXPECT_EQ(initializers.at(name + ":int8")->data_type(), onnx::TensorProto::INT8);
        EXPECT_EQ(floats(name + ":scale"),
                  std::vector<float>(t.quantization()->scale()->begin(), t.quantization()->scale()->end()))
            << name;
        continue;
      }
      ASSERT_TRUE(initializers.count(name + ":scale")) << name;
      EXPECT_EQ(floats(name + ":scale").at(0), t.quantization()->scale()->Get(0)) << name;
      const std::string& zp = initializers.at(name + ":zero_point")->raw_data();
      ASSERT_EQ(zp.size(), 1u);
      EXPECT_EQ(static_cast<int8_t>(zp[0]), t.quantization()->zero_point()->Get(0)) << name;
      ++quantized;
    }
    EXPECT_GT(quantized, 10);
  }
}

// A ceil-mode pool whose last window would start in the end padding: PyTorch and Kestrel drop it
// (5 -> 3 for 2x2/2 pad 1), ONNX's plain ceil rule keeps it (5 -> 4). The export must keep
// Kestrel's shape (floor mode with a longer end padding) so every peer computes Kestrel's windows.
TEST(OnnxExport, CeilPoolWhoseLastWindowStartsInThePaddingKeepsKestrelsShape) {
  model_file::ModelBuilder builder;
  data::InputConfig config;
  config.width = config.height = 5;
  config.mean = {0.5f, 0.5f, 0.5f};
  config.std_dev = {0.25f, 0.25f, 0.25f};
  config.quantization = data::FitInputQuantization(config.mean, config.std_dev);
  const fb::InputSpecT spec = model_file::MakeInputSpec(config);
  const int input = builder.AddActivation("input", fb::ElementType::INT8, {1, 5, 5, 3}, config.quantization.scale,
                                          config.quantization.zero_point);
  builder.SetInput(spec, input);
  const int pool = builder.AddActivation("pool", fb::ElementType::INT8, {1, 3, 3, 3}, config.quantization.scale,
                                         config.quantization.zero_point);
  builder.AddPool2D(Stage::kBackbone, "pool", fb::PoolKind::MAXIMUM, input, pool, 2, 2,
                    model_file::WindowGeometry::Square(2, 1), true);
  const int feature = builder.AddActivation("avgpool", fb::ElementType::INT8, {1, 1, 1, 3}, config.quantization.scale,
                                            config.quantization.zero_point);
  builder.AddPool2D(Stage::kBackbone, "avgpool", fb::PoolKind::AVERAGE, pool, feature, 3, 3,
                    model_file::WindowGeometry(), false);
  builder.SetFeatureTensor(feature);
  int regressors[2];
  for (int r = 0; r < 2; ++r) {
    const int rows = r == 0 ? 3 : 4;
    const std::string name = r == 0 ? "fc_position" : "fc_orientation";
    std::vector<int8_t> weights;
    for (int i = 0; i < rows * 3; ++i) weights.push_back(static_cast<int8_t>((i * 37) % 255 - 127));
    const int w = builder.AddWeights(name + "/weights", {rows, 3}, weights, {0.01f});
    const int b = builder.AddBias(name + "/bias", std::vector<int32_t>(size_t(rows), 100), feature, w);
    regressors[r] = builder.AddActivation(name, fb::ElementType::INT32, {1, rows}, 1.0f / (1 << 20), 0);
    builder.AddFullyConnected(Stage::kReadout, name, feature, w, b, regressors[r], false);
  }
  const int pose = builder.AddPoseTensor("pose");
  builder.AddPoseOutput(Stage::kReadout, "pose", regressors[0], regressors[1], pose);
  builder.SetOutputTensor(pose);
  TinyModel edge;
  edge.bytes = builder.Finish();
  edge.path = test_support::ProcessTempPath("ceil_edge.kestrel");
  model_file::WriteFileAtomically(edge.path, edge.bytes);

  for (const OnnxFlavour flavour : {OnnxFlavour::kFloat, OnnxFlavour::kQdq}) {
    onnx::ModelProto onnx_model = ReadOnnx(WriteOnnx(edge, flavour, "ceil_edge.onnx"));
    onnx::shape_inference::InferShapes(onnx_model);
    bool found = false;
    for (const auto& info : onnx_model.graph().value_info()) {
      if (info.name() != "pool") continue;
      found = true;
      std::vector<int64_t> dims;
      for (const auto& d : info.type().tensor_type().shape().dim()) dims.push_back(d.dim_value());
      EXPECT_EQ(dims, (std::vector<int64_t>{1, 3, 3, 3}));
    }
    EXPECT_TRUE(found) << onnx_export::OnnxFlavourName(flavour);
  }

  // The float file in OpenCV: max pool exact, the average pool within one LSB of Kestrel's.
  std::vector<int8_t> q(75);
  for (size_t i = 0; i < q.size(); ++i) q[i] = static_cast<int8_t>(int(i * 53 % 256) - 128);
  peers::KestrelPeer kestrel(edge.path, kernels::KernelChoice::kAuto, 1, q);
  peers::OpenCvPeer opencv("opencv", WriteOnnx(edge, OnnxFlavour::kFloat, "ceil_edge_float.onnx"), 1,
                           peers::MakePeerInput(kestrel.model(), q));
  const peers::Tensors ours = kestrel.Outputs(), theirs = opencv.Outputs();
  EXPECT_LE(MaxAbsDifference(ours.at("feature"), theirs.at("feature")), 1.0001 * config.quantization.scale);
}

std::string SourceDir() {
  const char* source = std::getenv("KESTREL_SOURCE_DIR");
  EXPECT_NE(source, nullptr) << "KESTREL_SOURCE_DIR is not set (run the test through ctest)";
  return source != nullptr ? source : ".";
}

bool OnnxRuntimeInstalled() {
  return std::filesystem::exists(SourceDir() + "/bench/peers/node_modules/onnxruntime-node/package.json") &&
         std::system("node --version > /dev/null 2>&1") == 0;
}

// ONNX Runtime runs both QDQ flavours; with uint8 activations it fuses every convolution into
// QLinearConv, its pose is Kestrel's up to quantization noise, and its int8 activations are
// Kestrel's within one LSB nearly everywhere (its requantization rounds differently).
TEST_P(OnnxExportTest, QdqOnnxRunsInOnnxRuntime) {
  if (!OnnxRuntimeInstalled()) GTEST_SKIP() << "onnxruntime-node is not installed in bench/peers (run_peers.sh does)";
  const TinyModel tiny = MakeTinyModel(GetParam());
  const std::vector<int8_t> q = FirstFrameInput(tiny.path);
  peers::KestrelPeer kestrel(tiny.path, kernels::KernelChoice::kAuto, 1, q);
  const Model& model = kestrel.model();
  const peers::PeerInput input = peers::MakePeerInput(model, q);
  const std::string work = test_support::ProcessTempPath("ort/");
  std::filesystem::create_directories(work);
  peers::NodeProcess node("node", SourceDir() + "/bench/peers/ort_server.js");

  onnx_export::OnnxOptions uint8;
  uint8.qdq_activations = onnx_export::QdqActivations::kUint8;
  uint8.probe_activations = true;
  const std::string optimized = work + "ort_optimized.onnx";
  peers::OrtPeer ort(node, "u8", "ort", WriteOnnx(tiny, OnnxFlavour::kQdq, "ort_u8.onnx", uint8), 1, input, work,
                     optimized);
  peers::OrtPeer ort_int8(node, "s8", "ort", WriteOnnx(tiny, OnnxFlavour::kQdq, "ort_s8.onnx"), 1, input, work);
  const peers::Tensors theirs = ort.Outputs(), theirs_int8 = ort_int8.Outputs(), ours = kestrel.Outputs();

  for (const peers::Tensors* result : {&theirs, &theirs_int8}) {
    const double scale = MaxAbs(result->at("feature").values);
    EXPECT_LE(MaxAbsDifference(ours.at("feature"), result->at("feature")), 0.05 * scale);
    EXPECT_LE(OrientationDegrees(ours.at("pose"), result->at("pose")), 5.0);
  }

  int convolutions = 0;
  for (int32_t i = 0; i < model.operator_count(Stage::kBackbone); ++i) {
    convolutions += model.op(Stage::kBackbone, i).options_type() == fb::OperatorOptions::Conv2DOptions;
  }
  int fused = 0, float_convolutions = 0;
  const onnx::ModelProto ran = ReadOnnx(optimized);
  for (const auto& n : ran.graph().node()) {
    fused += n.op_type() == "QLinearConv";
    float_convolutions += n.op_type() == "Conv";
  }
  EXPECT_EQ(fused, convolutions);
  EXPECT_EQ(float_convolutions, 0);

  const std::vector<std::string> names = onnx_export::OnnxTensorNames(model);
  int64_t values = 0, beyond_one = 0;
  for (const auto& [index, tensor] : kestrel.Int8Tensors()) {
    const auto probe = theirs.find(onnx_export::OnnxProbeName(names[size_t(index)]));
    ASSERT_NE(probe, theirs.end()) << names[size_t(index)];
    ASSERT_EQ(probe->second.values.size(), tensor.size());
    const fb::Tensor& t = model.tensor(index);
    for (size_t i = 0; i < tensor.size(); ++i) {
      const long theirs_q = std::lround(probe->second.values[i] / t.quantization()->scale()->Get(0)) +
                            t.quantization()->zero_point()->Get(0);
      ++values;
      beyond_one += std::abs(theirs_q - tensor[i]) > 1;
    }
  }
  EXPECT_GT(values, 10000);
  EXPECT_LT(double(beyond_one) / double(values), 0.01);
}

}  // namespace
}  // namespace kestrel
