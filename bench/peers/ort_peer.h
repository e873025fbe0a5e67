// ONNX Runtime peers: sessions in one long-lived node process (ort_server.js, npm package
// onnxruntime-node) driven over its stdin/stdout, so start-up is never timed and every frame is
// timed inside that process around session.run() alone.
#ifndef KESTREL_BENCH_PEERS_ORT_PEER_H_
#define KESTREL_BENCH_PEERS_ORT_PEER_H_

#include <sys/types.h>

#include <cstdio>
#include <nlohmann/json.hpp>
#include <string>

#include "bench/peers/peer.h"

namespace kestrel::peers {

class NodeProcess {
 public:
  // Starts `node script`; throws std::runtime_error when it cannot.
  NodeProcess(const std::string& node, const std::string& script);
  ~NodeProcess();
  NodeProcess(const NodeProcess&) = delete;
  NodeProcess& operator=(const NodeProcess&) = delete;

  // Sends one request and returns the reply; throws std::runtime_error with the server's error.
  nlohmann::json Request(const nlohmann::json& request);

 private:
  pid_t pid_ = -1;
  FILE* to_ = nullptr;
  FILE* from_ = nullptr;
};

class OrtPeer : public Peer {
 public:
  // Loads `onnx_path` as session `id` with `threads` intra-op threads and gives it `input`
  // (written as raw files under `work_dir`). With `optimized_path` ONNX Runtime also saves the
  // graph it runs there (to see what it fused).
  OrtPeer(NodeProcess& node, const std::string& id, const std::string& label, const std::string& onnx_path, int threads,
          const PeerInput& input, const std::string& work_dir, const std::string& optimized_path = "");

  std::string name() const override { return label_; }
  std::string details() const override { return details_; }
  std::vector<double> Time(int frames) override;
  Tensors Outputs() override;
  void SetInput(const PeerInput& input);

 private:
  NodeProcess& node_;
  std::string id_;
  std::string label_;
  std::string details_;
  std::string work_dir_;
};

}  // namespace kestrel::peers

#endif  // KESTREL_BENCH_PEERS_ORT_PEER_H_
