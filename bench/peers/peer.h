// One runtime in the peer benchmark (bench/run_peers.sh, docs/benchmark.md): it runs the same
// network on the same prepared input, times frames, and hands back its float outputs for the
// parity checks.
#ifndef KESTREL_BENCH_PEERS_PEER_H_
#define KESTREL_BENCH_PEERS_PEER_H_

#include <map>
#include <string>
#include <vector>

namespace kestrel::peers {

// A float tensor by name: the graph outputs of the ONNX files (trainer/onnx/onnx_export.h).
struct Tensor {
  std::vector<int64_t> dims;
  std::vector<float> values;
};
using Tensors = std::map<std::string, Tensor>;

// The network input every peer gets: the real value of Kestrel's int8 input tensor, NCHW, and the
// LSTM state inputs (zeros: one step from a reset).
struct PeerInput {
  Tensor image;   // "input" [1, C, H, W]
  Tensors state;  // "<h_state>", "<c_state>" [1, U] each
};

class Peer {
 public:
  virtual ~Peer() = default;
  virtual std::string name() const = 0;
  // What it runs, in a few words (file, data type, threads actually used).
  virtual std::string details() const = 0;
  // Runs `frames` frames on the input and returns each frame's time in ms.
  virtual std::vector<double> Time(int frames) = 0;
  // One more frame; its outputs by ONNX output name (only the float ones a peer can produce).
  virtual Tensors Outputs() = 0;
};

}  // namespace kestrel::peers

#endif  // KESTREL_BENCH_PEERS_PEER_H_
