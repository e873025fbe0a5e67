// The processes of one data-parallel training run, joined with torch's c10d: a TCPStore
// rendezvous that rank 0 serves at master_addr:master_port, then a ProcessGroupGloo (or, for a
// CUDA device in a libtorch built with NCCL, a ProcessGroupNCCL) for the collectives.
//
// Every rank calls the collectives in the same order. A peer that dies (its connections close)
// or stops answering for settings.timeout_s makes the call throw std::runtime_error saying so,
// so the survivors stop instead of hanging.
#ifndef KESTREL_TRAINER_TRAIN_TRAINING_GROUP_H_
#define KESTREL_TRAINER_TRAIN_TRAINING_GROUP_H_

#include <memory>
#include <string>
#include <vector>

#include <torch/torch.h>

#include "trainer/train/distributed_settings.h"

namespace kestrel::train {

class TrainingGroup {
 public:
  // Joins the rendezvous: rank 0 listens on master_port (every interface) and waits for the
  // others; they connect, retrying, until the timeout. Throws std::runtime_error naming the
  // address when that fails.
  explicit TrainingGroup(const DistributedSettings& settings);
  ~TrainingGroup();
  TrainingGroup(const TrainingGroup&) = delete;
  TrainingGroup& operator=(const TrainingGroup&) = delete;

  int rank() const { return settings_.rank; }
  int world_size() const { return settings_.world_size; }
  bool is_root() const { return settings_.rank == 0; }
  // "rank R of N", for messages.
  std::string Name() const;

  // Through the rendezvous store (usable before Start): rank 0's `value` on every rank; every
  // rank's `value`, in rank order, on rank 0 (and nothing elsewhere).
  std::string ShareFromRoot(const std::string& key, const std::string& value);
  std::vector<std::string> GatherAtRoot(const std::string& key, const std::string& value);

  // Starts the collectives for tensors that live on `device` (settings.backend chooses; "auto":
  // NCCL when `device` is CUDA and this build has NCCL, else Gloo). Every rank must pick the
  // same backend; a mismatch throws.
  void Start(const torch::Device& device);
  const std::string& backend() const { return backend_; }

  // In place; any device (Gloo works on CPU copies).
  void Broadcast(torch::Tensor& tensor);   // rank 0's values
  void SumInPlace(torch::Tensor& tensor);  // the sum over all ranks
  // Every rank's `tensor` (same shape and type everywhere), in rank order.
  std::vector<torch::Tensor> AllGather(const torch::Tensor& tensor);
  // Rank 0's bytes on every rank.
  void BroadcastBytes(std::string* bytes);
  // Returns when every rank got here.
  void Barrier();

 private:
  class Backend;
  torch::Tensor OnCollectiveDevice(const torch::Tensor& tensor) const;

  DistributedSettings settings_;
  std::string backend_;
  torch::Device collective_device_ = torch::kCPU;
  std::unique_ptr<Backend> impl_;
};

}  // namespace kestrel::train

#endif  // KESTREL_TRAINER_TRAIN_TRAINING_GROUP_H_
