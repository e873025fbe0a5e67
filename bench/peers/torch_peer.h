// libtorch peer: the same float network built op by op in libtorch (torch::conv2d, max_pool2d
// with ceil_mode, cat, linear, sigmoid/tanh) from the model file's dequantized weights: conv and
// FC weights s_w[o] * q, biases s_in * s_w[o] * b, as the float ONNX file.
#ifndef KESTREL_BENCH_PEERS_TORCH_PEER_H_
#define KESTREL_BENCH_PEERS_TORCH_PEER_H_

#include <memory>
#include <string>
#include <vector>

#include "bench/peers/peer.h"
#include "kestrel/model.h"

namespace kestrel::peers {

// torch::set_num_threads (intra-op), for the driver.
void SetTorchThreads(int threads);

class TorchPeer : public Peer {
 public:
  // `model` must outlive the peer. The thread count is process-wide (torch::set_num_threads):
  // the driver sets it. Throws std::runtime_error for an operator it cannot express.
  TorchPeer(const Model& model, int threads, const PeerInput& input);
  ~TorchPeer() override;

  std::string name() const override { return "libtorch float"; }
  std::string details() const override { return details_; }
  std::vector<double> Time(int frames) override;
  Tensors Outputs() override;

 private:
  struct Network;
  std::unique_ptr<Network> network_;
  std::string details_;
};

}  // namespace kestrel::peers

#endif  // KESTREL_BENCH_PEERS_TORCH_PEER_H_
