// How libtorch runs: threads, device, determinism, and the state of its random generators.
// Debian's libtorch starts with one intra-op thread here, and its OpenBLAS (used for the FC
// layers) would start its own pool beside libtorch's OpenMP pool; ConfigureEngine sets both.
#ifndef KESTREL_TRAINER_TRAIN_ENGINE_H_
#define KESTREL_TRAINER_TRAIN_ENGINE_H_

#include <string>

#include <torch/torch.h>

namespace kestrel::train {

struct EngineSettings {
  int threads = 0;  // intra-op threads; 0: every core this process may run on
  bool deterministic = false;
  std::string device = "cpu";
};

struct Engine {
  torch::Device device = torch::kCPU;
  int threads = 1;
};

// Sets libtorch's intra-op threads (OpenMP), one inter-op thread, OpenBLAS to one thread (it
// runs inside libtorch's parallel regions; two pools on the same cores only fight), and
// deterministic algorithms when asked (also cuDNN's, and CUBLAS_WORKSPACE_CONFIG for cuBLAS; an
// op that has no deterministic kernel on the device warns).
// Throws std::invalid_argument for a device libtorch cannot use, naming it, and for more threads
// than the cores this process may run on.
Engine ConfigureEngine(const EngineSettings& settings);

// The default generators' states (CPU and, on a CUDA device, that device's), for checkpoints.
struct GeneratorStates {
  torch::Tensor cpu;
  torch::Tensor device;  // undefined on CPU
};
GeneratorStates SaveGeneratorStates(const torch::Device& device);
void RestoreGeneratorStates(const GeneratorStates& states, const torch::Device& device);

}  // namespace kestrel::train

#endif  // KESTREL_TRAINER_TRAIN_ENGINE_H_
