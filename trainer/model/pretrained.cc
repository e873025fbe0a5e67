#include "trainer/model/pretrained.h"

#include <filesystem>
#include <stdexcept>

#include <opencv2/dnn.hpp>
#include <opencv2/dnn/all_layers.hpp>

namespace kestrel::model {
namespace {

namespace fs = std::filesystem;

// A convolution of the file with the BatchNorm that follows it, if any.
struct FileConv {
  std::string name;
  cv::Mat weight;  // [out, in, k, k]
  cv::Mat bias;    // [out] or empty
  std::vector<size_t> strides;
  std::vector<size_t> pads;
  bool has_bn = false;
  std::string bn_name;
  cv::Mat bn_mean, bn_var, bn_gamma, bn_beta;  // gamma / beta empty when the file has none
  float bn_eps = 0;
};

std::string ShapeString(const std::vector<int64_t>& shape) {
  std::string s = "[";
  for (size_t i = 0; i < shape.size(); ++i) s += (i ? ", " : "") + std::to_string(shape[i]);
  return s + "]";
}

std::vector<int64_t> MatShape(const cv::Mat& m) { return std::vector<int64_t>(m.size.p, m.size.p + m.dims); }

// Layers the PoseNet heads replace: torchvision's auxiliary classifiers and classifier, BVLC's
// loss1 / loss2 / loss3 branches.
bool IsClassifierLayer(const std::string& name) {
  for (const char* prefix : {"/aux1/", "/aux2/", "/fc/", "aux1.", "aux2."}) {
    if (name.find(prefix) != std::string::npos) return true;
  }
  for (const char* prefix : {"loss1/", "loss2/", "loss3/"}) {
    if (name.rfind(prefix, 0) == 0) return true;
  }
  return false;
}

// A float tensor holding a copy of `m` with `shape`.
torch::Tensor ToTensor(const cv::Mat& m, const std::vector<int64_t>& shape) {
  cv::Mat f;
  m.convertTo(f, CV_32F);
  if (!f.isContinuous()) f = f.clone();
  return torch::from_blob(f.ptr<float>(), shape, torch::kFloat).clone();
}

std::vector<FileConv> ReadConvolutions(const cv::dnn::Net& net, const std::string& file, PretrainedReport* report) {
  std::vector<FileConv> convs;
  bool dropped_lrn = false;
  for (const std::string& name : net.getLayerNames()) {
    const cv::Ptr<cv::dnn::Layer> layer = net.getLayer(net.getLayerId(name));
    if (IsClassifierLayer(name)) continue;
    if (convs.empty() && layer->type != "Convolution" && layer->type != "Input") {
      throw std::runtime_error(file + ": layer '" + name + "' (" + layer->type +
                               ") comes before the first convolution; the backbone starts with conv1. A torchvision "
                               "file exported with transform_input=True transforms its input first: export it "
                               "with transform_input=False and give the normalisation its weights expect");
    }
    if (layer->type == "Convolution") {
      auto* conv = dynamic_cast<cv::dnn::BaseConvolutionLayer*>(layer.get());
      if (conv == nullptr || layer->blobs.empty()) {
        throw std::runtime_error(file + ": convolution '" + name + "' has no weights");
      }
      FileConv c;
      c.name = name;
      c.weight = layer->blobs[0];
      if (layer->blobs.size() > 1) c.bias = layer->blobs[1];
      c.strides = conv->strides;
      c.pads = conv->pads_begin;
      convs.push_back(std::move(c));
    } else if (layer->type == "BatchNorm") {
      auto* bn = dynamic_cast<cv::dnn::BatchNormLayer*>(layer.get());
      if (convs.empty() || convs.back().has_bn || bn == nullptr) {
        throw std::runtime_error(file + ": BatchNorm '" + name + "' does not follow a convolution");
      }
      // OpenCV's order: mean, variance, then scale and shift when present.
      FileConv& c = convs.back();
      c.has_bn = true;
      c.bn_name = name;
      c.bn_mean = layer->blobs.at(0);
      c.bn_var = layer->blobs.at(1);
      size_t next = 2;
      if (bn->hasWeights) c.bn_gamma = layer->blobs.at(next++);
      if (bn->hasBias) c.bn_beta = layer->blobs.at(next++);
      c.bn_eps = bn->epsilon;
    } else if (layer->type == "LRN") {
      dropped_lrn = true;
    }
  }
  if (dropped_lrn) report->notes.push_back("LRN layers dropped (the backbone has BatchNorm instead)");
  return convs;
}

// Which file channels each of our input channels feeds (see pretrained.h).
std::vector<std::vector<int>> ChannelMap(const InputNormalisation& fed, const InputNormalisation& file,
                                         int64_t file_channels, const std::string& file_name) {
  const int fed_channels = fed.order == ChannelOrder::kGray ? 1 : 3;
  if (file_channels == 1 && fed_channels == 1) return {{0}};
  if (file_channels != 3) {
    throw std::runtime_error(file_name + ": conv1 takes " + std::to_string(file_channels) +
                             " channels, the network is fed " + std::to_string(fed_channels));
  }
  if (fed_channels == 1) return {{0, 1, 2}};
  const bool swap = (fed.order == ChannelOrder::kBgr) != (file.order == ChannelOrder::kBgr);
  return swap ? std::vector<std::vector<int>>{{2}, {1}, {0}} : std::vector<std::vector<int>>{{0}, {1}, {2}};
}

// conv1's weight for our normalisation, and the constant it adds to every output (pretrained.h).
std::pair<torch::Tensor, torch::Tensor> AdaptFirstConv(const torch::Tensor& weight, const InputNormalisation& fed,
                                                       const InputNormalisation& file, const std::string& file_name) {
  const auto map = ChannelMap(fed, file, weight.size(1), file_name);
  std::vector<torch::Tensor> channels;
  torch::Tensor offset = torch::zeros({weight.size(0)});
  for (size_t c = 0; c < map.size(); ++c) {
    torch::Tensor w = torch::zeros({weight.size(0), weight.size(2), weight.size(3)});
    for (int fc : map[c]) {
      const torch::Tensor file_w = weight.select(1, fc);
      w += file_w * (fed.std_dev[c] / file.std_dev[fc]);
      offset += file_w.sum({1, 2}) * ((fed.mean[c] - file.mean[fc]) / file.std_dev[fc]);
    }
    channels.push_back(w);
  }
  return {torch::stack(channels, 1), offset};
}

}  // namespace

InputNormalisation BvlcNormalisation() {
  InputNormalisation n;
  n.mean = {104.f / 255.f, 117.f / 255.f, 123.f / 255.f};
  n.std_dev = {1.f / 255.f, 1.f / 255.f, 1.f / 255.f};
  n.order = ChannelOrder::kBgr;
  return n;
}

PretrainedReport LoadPretrainedBackbone(GoogLeNetBackbone& backbone, const PretrainedOptions& options,
                                        const InputNormalisation& fed) {
  const fs::path path = options.path;
  if (!fs::exists(path)) throw std::runtime_error("pretrained weights: no file " + path.string());
  const bool caffe = path.extension() == ".caffemodel";
  if (!caffe && path.extension() != ".onnx") {
    throw std::runtime_error("pretrained weights: " + path.string() + " is neither .onnx nor .caffemodel");
  }
  const std::string file = path.string();
  cv::dnn::Net net;
  try {
    if (caffe) {
      const fs::path prototxt =
          options.prototxt.empty() ? path.parent_path() / "deploy.prototxt" : fs::path(options.prototxt);
      if (!fs::exists(prototxt)) throw std::runtime_error("no prototxt " + prototxt.string() + " (give one)");
      net = cv::dnn::readNetFromCaffe(prototxt.string(), file);
    } else {
      net = cv::dnn::readNetFromONNX(file);
    }
  } catch (const cv::Exception& e) {
    throw std::runtime_error(file + ": OpenCV could not read it: " + e.what());
  }

  PretrainedReport report;
  const std::vector<FileConv> file_convs = ReadConvolutions(net, file, &report);
  const auto convs = backbone->named_convs();
  const InputNormalisation file_normalisation = options.file_normalisation ? *options.file_normalisation
                                                : caffe                    ? BvlcNormalisation()
                                                                           : fed;

  torch::NoGradGuard no_grad;
  bool cropped = false;
  bool folded = false;
  for (size_t i = 0; i < convs.size(); ++i) {
    const auto& [name, module] = convs[i];
    const std::string where = "backbone conv '" + name + "' (#" + std::to_string(i + 1) + ")";
    if (i >= file_convs.size()) {
      throw std::runtime_error(file + ": the file ends after " + std::to_string(file_convs.size()) + " convolutions; " +
                               where + " has no counterpart");
    }
    const FileConv& fc = file_convs[i];
    const std::vector<int64_t> ours = module->conv->weight.sizes().vec();
    std::vector<int64_t> theirs = MatShape(fc.weight);
    torch::Tensor weight = ToTensor(fc.weight, theirs);
    int64_t expected_pad = module->spec.padding;
    const bool five_to_three = theirs.size() == 4 && ours.size() == 4 && theirs[2] == 5 && theirs[3] == 5 &&
                               ours[2] == 3 && ours[3] == 3 && theirs[0] == ours[0] && theirs[1] == ours[1];
    if (five_to_three) {
      if (!options.crop_5x5) {
        throw std::runtime_error(file + ": layer '" + fc.name + "' has a 5x5 kernel where " + where +
                                 " (torchvision's layout) has 3x3; BVLC GoogLeNet's 5x5 branches do not map onto it. "
                                 "Pass --pretrained-crop-5x5 to take the centre 3x3 of each kernel (lossy)");
      }
      weight = weight.slice(2, 1, 4).slice(3, 1, 4).contiguous();
      theirs = weight.sizes().vec();
      expected_pad += 1;  // the 5x5 conv pads by 2 for the same output size
      cropped = true;
    }
    if (theirs != ours) {
      throw std::runtime_error(file + ": layer '" + fc.name + "' has weights " + ShapeString(theirs) + " but " + where +
                               " expects " + ShapeString(ours) +
                               " (is the width multiplier the file's? the input channel count?)");
    }
    const int64_t stride = module->spec.stride;
    if (fc.strides.empty() || static_cast<int64_t>(fc.strides[0]) != stride || fc.pads.empty() ||
        static_cast<int64_t>(fc.pads[0]) != expected_pad) {
      throw std::runtime_error(file + ": layer '" + fc.name + "' has stride " +
                               (fc.strides.empty() ? "?" : std::to_string(fc.strides[0])) + " and padding " +
                               (fc.pads.empty() ? "?" : std::to_string(fc.pads[0])) + " but " + where + " has stride " +
                               std::to_string(stride) + " and padding " + std::to_string(expected_pad));
    }
    const int64_t out = ours[0];
    torch::Tensor offset = torch::zeros({out});
    if (i == 0) std::tie(weight, offset) = AdaptFirstConv(weight, fed, file_normalisation, file);

    const torch::nn::BatchNorm2d& bn = module->bn;
    const double eps = bn->options.eps();
    if (fc.has_bn) {
      for (const cv::Mat* m : {&fc.bn_mean, &fc.bn_var}) {
        if (static_cast<int64_t>(m->total()) != out) {
          throw std::runtime_error(file + ": BatchNorm '" + fc.bn_name + "' has " + std::to_string(m->total()) +
                                   " channels, " + where + " has " + std::to_string(out));
        }
      }
      // Same normalised value with our eps: var' + eps = var + eps_file.
      bn->running_mean.copy_(ToTensor(fc.bn_mean, {out}) - offset);
      bn->running_var.copy_(ToTensor(fc.bn_var, {out}) + (fc.bn_eps - eps));
      bn->weight.copy_(fc.bn_gamma.empty() ? torch::ones({out}) : ToTensor(fc.bn_gamma, {out}));
      bn->bias.copy_(fc.bn_beta.empty() ? torch::zeros({out}) : ToTensor(fc.bn_beta, {out}));
      ++report.batch_norms;
    } else {
      const torch::Tensor bias = fc.bias.empty() ? torch::zeros({out}) : ToTensor(fc.bias, {out});
      bn->running_mean.zero_();
      bn->running_var.fill_(1.0 - eps);
      bn->weight.fill_(1.0);
      bn->bias.copy_(bias + offset);
      folded = true;
    }
    module->conv->weight.copy_(weight);
    ++report.convolutions;
  }
  if (file_convs.size() > convs.size()) {
    throw std::runtime_error(file + ": layer '" + file_convs[convs.size()].name + "' is a convolution beyond the " +
                             std::to_string(convs.size()) + " of the backbone");
  }
  if (folded) report.notes.push_back("convolutions without BatchNorm: BN set to the identity plus the conv bias");
  if (cropped) report.notes.push_back("5x5 kernels cropped to their centre 3x3");
  return report;
}

}  // namespace kestrel::model
