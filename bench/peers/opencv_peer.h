// OpenCV dnn peer: Debian's OpenCV reading one of the exported ONNX files, its own CPU backend.
#ifndef KESTREL_BENCH_PEERS_OPENCV_PEER_H_
#define KESTREL_BENCH_PEERS_OPENCV_PEER_H_

#include <opencv2/dnn.hpp>
#include <string>
#include <vector>

#include "bench/peers/peer.h"

namespace kestrel::peers {

class OpenCvPeer : public Peer {
 public:
  // Throws std::runtime_error (with the importer's reason) when OpenCV cannot read the file, and
  // cv::Exception when it cannot run it.
  // The thread count is process-wide (cv::setNumThreads): the driver sets it.
  OpenCvPeer(const std::string& label, const std::string& onnx_path, int threads, const PeerInput& input);

  std::string name() const override { return label_; }
  std::string details() const override { return details_; }
  std::vector<double> Time(int frames) override;
  Tensors Outputs() override;

 private:
  void Forward(std::vector<cv::Mat>* outputs);

  std::string label_;
  std::string details_;
  cv::dnn::Net net_;
  cv::Mat image_;
  std::vector<std::pair<std::string, cv::Mat>> state_;
  std::vector<std::string> output_names_;
};

}  // namespace kestrel::peers

#endif  // KESTREL_BENCH_PEERS_OPENCV_PEER_H_
