#include "trainer/train/engine.h"

#include "trainer/util/cores.h"

#include <dlfcn.h>

#include <cstdlib>
#include <mutex>
#include <optional>
#include <stdexcept>
#include <string>
#include <thread>

namespace kestrel::train {
namespace {

// OpenBLAS is whatever libblas.so.3 resolves to (Debian's alternatives), so look the setter up
// at run time instead of linking against it: the reference BLAS has none and needs none.
void SetBlasThreads(int threads) {
  using SetThreads = void (*)(int);
  if (auto set = reinterpret_cast<SetThreads>(dlsym(RTLD_DEFAULT, "openblas_set_num_threads"))) set(threads);
}

torch::Device ParseDevice(const std::string& name) {
  std::optional<torch::Device> device;
  try {
    device = torch::Device(name);
  } catch (const c10::Error&) {
    throw std::invalid_argument("device '" + name + "': not a device name (cpu, cuda, cuda:N)");
  }
  if (device->is_cuda()) {
    if (!torch::cuda::is_available()) {
      throw std::invalid_argument("device '" + name +
                                  "': this libtorch has no usable CUDA (build against a CUDA "
                                  "libtorch to train on a GPU)");
    }
    if (device->has_index() && device->index() >= static_cast<int>(torch::cuda::device_count())) {
      throw std::invalid_argument("device '" + name + "': only " + std::to_string(torch::cuda::device_count()) +
                                  " CUDA devices");
    }
  } else if (!device->is_cpu()) {
    throw std::invalid_argument("device '" + name + "': only cpu and cuda are supported");
  }
  return *device;
}

}  // namespace

Engine ConfigureEngine(const EngineSettings& settings) {
  Engine engine;
  engine.device = ParseDevice(settings.device);
  // More intra-op threads than cores only fight over them (1000 on 2 cores stalls the machine).
  engine.threads = util::CheckedThreadCount("threads", settings.threads);
  // The inter-op pool can be sized once per process, before its first use.
  // Training runs no inter-op parallel work, so a pool someone else started first is harmless.
  static std::once_flag interop_once;
  std::call_once(interop_once, [] {
    try {
      at::set_num_interop_threads(1);
    } catch (const c10::Error&) {
    }
  });
  torch::set_num_threads(engine.threads);
  SetBlasThreads(1);
  if (settings.deterministic) {
    setenv("CUBLAS_WORKSPACE_CONFIG", ":4096:8", /*overwrite=*/0);
  }
  // warn_only: an op without a deterministic kernel on the device (the auxiliary heads' adaptive
  // pool on CUDA) warns instead of stopping the run.
  at::globalContext().setDeterministicAlgorithms(settings.deterministic, /*warn_only=*/true);
  at::globalContext().setDeterministicCuDNN(settings.deterministic);
  at::globalContext().setBenchmarkCuDNN(!settings.deterministic);
  return engine;
}

GeneratorStates SaveGeneratorStates(const torch::Device& device) {
  GeneratorStates states;
  auto save = [](at::Generator generator) {  // a handle: copies share the generator
    std::lock_guard<std::mutex> lock(generator.mutex());
    return generator.get_state();
  };
  states.cpu = save(at::globalContext().defaultGenerator(torch::kCPU));
  if (device.is_cuda()) states.device = save(at::globalContext().defaultGenerator(device));
  return states;
}

void RestoreGeneratorStates(const GeneratorStates& states, const torch::Device& device) {
  auto restore = [](at::Generator generator, const torch::Tensor& state) {
    std::lock_guard<std::mutex> lock(generator.mutex());
    generator.set_state(state);
  };
  restore(at::globalContext().defaultGenerator(torch::kCPU), states.cpu);
  if (device.is_cuda() && states.device.defined()) {
    restore(at::globalContext().defaultGenerator(device), states.device);
  }
}

}  // namespace kestrel::train
