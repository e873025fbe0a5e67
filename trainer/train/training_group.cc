#include "trainer/train/training_group.h"

#include <chrono>
#include <cstdlib>
#include <cstring>
#include <functional>
#include <stdexcept>

#include <torch/csrc/distributed/c10d/ProcessGroupGloo.hpp>
#include <torch/csrc/distributed/c10d/TCPStore.hpp>
#ifdef USE_C10D_NCCL
#include <torch/csrc/distributed/c10d/ProcessGroupNCCL.hpp>
#endif

namespace kestrel::train {
namespace {

// libtorch 2.x made the process groups' engines c10d::Backend; in 1.13 they are ProcessGroups.
// Both have the same collective calls.
#if TORCH_VERSION_MAJOR >= 2
using C10dBackend = c10d::Backend;
#else
using C10dBackend = c10d::ProcessGroup;
#endif

std::chrono::milliseconds Milliseconds(double seconds) {
  return std::chrono::milliseconds(static_cast<int64_t>(seconds * 1000.0));
}

// The message without libtorch's backtrace, first line only.
std::string Reason(const std::exception& e) {
  std::string text = e.what();
  if (const auto* c10_error = dynamic_cast<const c10::Error*>(&e)) text = c10_error->what_without_backtrace();
  return text.substr(0, text.find('\n'));
}

bool IsLoopback(const std::string& host) { return host == "localhost" || host.rfind("127.", 0) == 0 || host == "::1"; }

// The interface Gloo's connections use: GLOO_SOCKET_IFNAME (torch's variable) when set, the
// loopback interface when the whole group runs on this machine, else the address this
// machine's host name resolves to (Gloo's default).
std::shared_ptr<gloo::transport::Device> GlooDevice(const std::string& master_addr) {
  if (const char* names = std::getenv("GLOO_SOCKET_IFNAME"); names != nullptr && *names != '\0') {
    const std::string list = names;
    return c10d::ProcessGroupGloo::createDeviceForInterface(list.substr(0, list.find(',')));
  }
  if (IsLoopback(master_addr)) {
    return c10d::ProcessGroupGloo::createDeviceForHostname(master_addr == "localhost" ? "127.0.0.1" : master_addr);
  }
  return c10d::ProcessGroupGloo::createDefaultDevice();
}

}  // namespace

class TrainingGroup::Backend {
 public:
  c10::intrusive_ptr<c10d::Store> store;
  c10::intrusive_ptr<C10dBackend> collectives;
};

TrainingGroup::TrainingGroup(const DistributedSettings& settings) : settings_(settings), impl_(new Backend) {
  c10d::TCPStoreOptions options;
  options.port = static_cast<uint16_t>(settings_.master_port);
  options.isServer = is_root();
  options.numWorkers = static_cast<size_t>(settings_.world_size);
  options.waitWorkers = true;
  options.timeout = Milliseconds(settings_.timeout_s);
  const std::string address = settings_.master_addr + ":" + std::to_string(settings_.master_port);
  try {
    impl_->store = c10::make_intrusive<c10d::TCPStore>(settings_.master_addr, options);
  } catch (const std::exception& e) {
    if (is_root()) {
      throw std::runtime_error(Name() + ": the rendezvous on port " + std::to_string(settings_.master_port) +
                               " failed (port in use, or not all " + std::to_string(settings_.world_size) +
                               " processes joined within " + std::to_string(settings_.timeout_s) + " s): " + Reason(e));
    }
    throw std::runtime_error(Name() + ": cannot join rank 0's rendezvous at " + address + " within " +
                             std::to_string(settings_.timeout_s) +
                             " s (is rank 0 running there, and the port open in its firewall?): " + Reason(e));
  }
}

TrainingGroup::~TrainingGroup() = default;

std::string TrainingGroup::Name() const {
  return "rank " + std::to_string(settings_.rank) + " of " + std::to_string(settings_.world_size);
}

std::string TrainingGroup::ShareFromRoot(const std::string& key, const std::string& value) {
  const std::string store_key = "kestrel/" + key;
  try {
    if (is_root()) {
      impl_->store->set(store_key, std::vector<uint8_t>(value.begin(), value.end()));
      return value;
    }
    const std::vector<uint8_t> bytes = impl_->store->get(store_key);
    return std::string(bytes.begin(), bytes.end());
  } catch (const std::exception& e) {
    throw std::runtime_error(Name() + ": rank 0 did not share its " + key +
                             " (it stopped; its own output says why): " + Reason(e));
  }
}

std::vector<std::string> TrainingGroup::GatherAtRoot(const std::string& key, const std::string& value) {
  const std::string prefix = "kestrel/" + key + "/";
  std::vector<std::string> values;
  int from = rank();
  try {
    impl_->store->set(prefix + std::to_string(rank()), std::vector<uint8_t>(value.begin(), value.end()));
    if (!is_root()) return values;
    for (from = 0; from < world_size(); ++from) {
      const std::vector<uint8_t> bytes = impl_->store->get(prefix + std::to_string(from));
      values.emplace_back(bytes.begin(), bytes.end());
    }
  } catch (const std::exception& e) {
    throw std::runtime_error(Name() + ": rank " + std::to_string(from) + " did not send its " + key +
                             " (it stopped; its own output says why): " + Reason(e));
  }
  return values;
}

void TrainingGroup::Start([[maybe_unused]] const torch::Device& device) {  // unused without NCCL
  std::string backend = settings_.backend;
  if (backend == "auto") {
#ifdef USE_C10D_NCCL
    backend = device.is_cuda() ? "nccl" : "gloo";
#else
    backend = "gloo";
#endif
  }
  const std::string root_backend = ShareFromRoot("backend", backend);
  if (root_backend != backend) {
    throw std::runtime_error(Name() + ": would use the " + backend + " backend, rank 0 uses " + root_backend +
                             " (give every process the same kind of --device, or --dist-backend)");
  }
  try {
    if (backend == "nccl") {
#ifdef USE_C10D_NCCL
      if (!device.is_cuda()) throw std::invalid_argument("the nccl backend needs a CUDA --device (cuda:LOCAL_RANK)");
      auto options = c10d::ProcessGroupNCCL::Options::create();
      options->timeout = Milliseconds(settings_.timeout_s);
      impl_->collectives =
          c10::make_intrusive<c10d::ProcessGroupNCCL>(impl_->store, rank(), world_size(), std::move(options));
      collective_device_ = device;
#else
      throw std::invalid_argument(
          "this build has no NCCL (build against a CUDA libtorch with NCCL; see "
          "docs/distributed.md)");
#endif
    } else {
      auto options = c10d::ProcessGroupGloo::Options::create(Milliseconds(settings_.timeout_s));
      options->devices.push_back(GlooDevice(settings_.master_addr));
      impl_->collectives =
          c10::make_intrusive<c10d::ProcessGroupGloo>(impl_->store, rank(), world_size(), std::move(options));
      collective_device_ = torch::kCPU;
    }
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(Name() + ": " + e.what());
  } catch (const std::exception& e) {
    throw std::runtime_error(
        Name() + ": cannot connect the " + backend + " process group (a process stopped, or " +
        "the machines cannot reach each other: GLOO_SOCKET_IFNAME picks the interface): " + Reason(e));
  }
  backend_ = backend;
}

torch::Tensor TrainingGroup::OnCollectiveDevice(const torch::Tensor& tensor) const {
  return tensor.to(collective_device_).contiguous();
}

namespace {

// Runs one collective and waits for it; a failure (a peer that died or timed out) becomes a
// message that says what happened.
void RunCollective(const std::string& who, const char* what, double timeout_s,
                   const std::function<c10::intrusive_ptr<c10d::Work>()>& start) {
  try {
    start()->wait();
  } catch (const std::exception& e) {
    throw std::runtime_error("distributed training, " + who + ": " + what +
                             " failed: another process of the group died, was stopped or cannot be reached "
                             "(no answer within " +
                             std::to_string(static_cast<int>(timeout_s)) + " s, or its connection closed; " +
                             "its own output says why): " + Reason(e));
  }
}

}  // namespace

void TrainingGroup::Broadcast(torch::Tensor& tensor) {
  std::vector<torch::Tensor> tensors = {OnCollectiveDevice(tensor)};
  RunCollective(Name(), "broadcast", settings_.timeout_s, [&] { return impl_->collectives->broadcast(tensors); });
  if (tensors[0].data_ptr() != tensor.data_ptr()) tensor.copy_(tensors[0]);
}

void TrainingGroup::SumInPlace(torch::Tensor& tensor) {
  std::vector<torch::Tensor> tensors = {OnCollectiveDevice(tensor)};
  RunCollective(Name(), "all-reduce", settings_.timeout_s, [&] { return impl_->collectives->allreduce(tensors); });
  if (tensors[0].data_ptr() != tensor.data_ptr()) tensor.copy_(tensors[0]);
}

std::vector<torch::Tensor> TrainingGroup::AllGather(const torch::Tensor& tensor) {
  std::vector<torch::Tensor> inputs = {OnCollectiveDevice(tensor)};
  std::vector<std::vector<torch::Tensor>> outputs(1);
  for (int r = 0; r < world_size(); ++r) outputs[0].push_back(torch::empty_like(inputs[0]));
  RunCollective(Name(), "all-gather", settings_.timeout_s,
                [&] { return impl_->collectives->allgather(outputs, inputs); });
  for (torch::Tensor& t : outputs[0]) t = t.to(tensor.device());
  return outputs[0];
}

void TrainingGroup::BroadcastBytes(std::string* bytes) {
  torch::Tensor size = torch::tensor({static_cast<int64_t>(bytes->size())}, torch::kLong);
  Broadcast(size);
  torch::Tensor data = torch::empty({size.item<int64_t>()}, torch::kUInt8);
  if (is_root()) std::memcpy(data.data_ptr(), bytes->data(), bytes->size());
  Broadcast(data);
  bytes->assign(static_cast<const char*>(data.data_ptr()), static_cast<size_t>(data.numel()));
}

void TrainingGroup::Barrier() {
  // An all-reduce, not c10d's barrier: NCCL's barrier guesses the GPU from the rank.
  torch::Tensor token = torch::zeros({1});
  SumInPlace(token);
}

}  // namespace kestrel::train
