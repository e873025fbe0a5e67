// The Kestrel peer: the int8 runtime on the model file itself (carried-state mode, reset before
// each frame, so the LSTM head runs one step from zero state as the ONNX graphs do).
#ifndef KESTREL_BENCH_PEERS_KESTREL_PEER_H_
#define KESTREL_BENCH_PEERS_KESTREL_PEER_H_

#include <cstdint>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "bench/peers/peer.h"
#include "kestrel/kernels/select.h"
#include "tools/host/host_session.h"
#include "tools/host/thread_pool.h"

namespace kestrel::peers {

class KestrelPeer : public Peer {
 public:
  // `input` is the int8 input tensor (NHWC) every frame gets; `threads` > 1 gives the kernels a
  // worker pool of that many threads. `name` labels the peer's row.
  KestrelPeer(const std::string& model_path, kernels::KernelChoice kernels, int threads, std::vector<int8_t> input,
              std::string name = "Kestrel int8");

  std::string name() const override { return name_; }
  std::string details() const override { return details_; }
  std::vector<double> Time(int frames) override;
  // "pose" and "feature", dequantized.
  Tensors Outputs() override;

  // Every int8 tensor an operator writes, by tensor index, converted to NCHW (or [1, N]).
  std::map<int32_t, std::vector<int8_t>> Int8Tensors();

  const Model& model() const { return session_.model(); }
  void SetInput(std::vector<int8_t> input) { input_ = std::move(input); }

 private:
  std::unique_ptr<host::ThreadPool> workers_;  // before session_, which uses it
  host::HostSession session_;
  std::vector<int8_t> input_;
  std::string name_;
  std::string details_;
  Pose last_pose_{};
};

// Runs one frame of a fresh session on `frame` and returns the int8 input tensor it made (the
// runtime's own preprocessing).
std::vector<int8_t> KestrelInputTensor(const std::string& model_path, const Frame& frame);

// The input every peer gets: the real values s * (q - zp) of Kestrel's int8 input tensor `q`
// (NHWC) as NCHW, and zero LSTM states under their ONNX names.
PeerInput MakePeerInput(const Model& model, const std::vector<int8_t>& q);

}  // namespace kestrel::peers

#endif  // KESTREL_BENCH_PEERS_KESTREL_PEER_H_
