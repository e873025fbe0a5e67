#include "bench/peers/opencv_peer.h"

#include <filesystem>
#include <opencv2/core/utility.hpp>
#include <stdexcept>

#include "tools/host/timing.h"

namespace kestrel::peers {
namespace {

cv::Mat ToMat(const Tensor& t) {
  const std::vector<int> dims(t.dims.begin(), t.dims.end());
  cv::Mat m(static_cast<int>(dims.size()), dims.data(), CV_32F);
  std::copy(t.values.begin(), t.values.end(), m.ptr<float>());
  return m;
}

// readNetFromONNX, failing with the importer's own account of the node it rejected (cv::Exception's
// err; its what() is a generic "handleNode" line).
cv::dnn::Net ReadNet(const std::string& path) {
  try {
    return cv::dnn::readNetFromONNX(path);
  } catch (const cv::Exception& e) {
    std::string reason;  // e.err without its "> " quoting and line breaks
    for (size_t i = 0; i < e.err.size(); ++i) {
      if (e.err.compare(i, 2, "> ") == 0) {
        ++i;
      } else if (e.err[i] != '\n') {
        reason += e.err[i];
      } else if (!reason.empty() && reason.back() != ' ') {
        reason += ' ';
      }
    }
    while (!reason.empty() && reason.back() == ' ') reason.pop_back();
    throw std::runtime_error("OpenCV " CV_VERSION " cannot import " + std::filesystem::path(path).filename().string() +
                             ": " + reason);
  }
}

}  // namespace

OpenCvPeer::OpenCvPeer(const std::string& label, const std::string& onnx_path, int threads, const PeerInput& input)
    : label_(label), net_(ReadNet(onnx_path)), image_(ToMat(input.image)) {
  net_.setPreferableBackend(cv::dnn::DNN_BACKEND_OPENCV);
  net_.setPreferableTarget(cv::dnn::DNN_TARGET_CPU);
  for (const auto& [name, tensor] : input.state) state_.emplace_back(name, ToMat(tensor));
  output_names_ = net_.getUnconnectedOutLayersNames();
  details_ = "OpenCV " + std::string(CV_VERSION) + " dnn, " + std::filesystem::path(onnx_path).filename().string() +
             ", " + std::to_string(threads) + " thread(s)";
  std::vector<cv::Mat> outputs;
  Forward(&outputs);  // the first forward allocates and fuses: fail here, not while timing
}

void OpenCvPeer::Forward(std::vector<cv::Mat>* outputs) {
  net_.setInput(image_, "input");
  for (const auto& [name, mat] : state_) net_.setInput(mat, name);
  net_.forward(*outputs, output_names_);
}

std::vector<double> OpenCvPeer::Time(int frames) {
  std::vector<double> ms;
  std::vector<cv::Mat> outputs;
  for (int f = 0; f < frames; ++f) {
    const double start = host::NowMs();
    Forward(&outputs);
    ms.push_back(host::NowMs() - start);
  }
  return ms;
}

Tensors OpenCvPeer::Outputs() {
  std::vector<cv::Mat> outputs;
  Forward(&outputs);
  Tensors tensors;
  for (size_t i = 0; i < outputs.size(); ++i) {
    const cv::Mat m = outputs[i].isContinuous() ? outputs[i] : outputs[i].clone();
    if (m.depth() != CV_32F) continue;
    Tensor t;
    for (int d = 0; d < m.dims; ++d) t.dims.push_back(m.size[d]);
    t.values.assign(m.ptr<float>(), m.ptr<float>() + m.total());
    tensors[output_names_[i]] = t;
  }
  return tensors;
}

}  // namespace kestrel::peers
