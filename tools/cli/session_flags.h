// The session flags `kestrel inspect`, `run` and `bench` share (--mode, --window), and the kernel
// flags of the commands that run the network (--kernels, --threads).
#ifndef KESTREL_TOOLS_CLI_SESSION_FLAGS_H_
#define KESTREL_TOOLS_CLI_SESSION_FLAGS_H_

#include <CLI/CLI.hpp>
#include <memory>
#include <string>

#include "kestrel/session.h"
#include "tools/host/kernel_choice.h"
#include "tools/host/thread_pool.h"
#include "trainer/util/cores.h"

namespace kestrel::tools {

struct SessionFlags {
  std::string mode = "window";
  int window = 0;

  void AddTo(CLI::App* command) {
    command
        ->add_option("--mode", mode, "LSTM head: 'window' (sliding window of the last L features) or 'carried' state")
        ->check(CLI::IsMember({"window", "carried"}))
        ->capture_default_str();
    command->add_option("--window", window, "sliding window length L (0: the model's sequence_length)")
        ->check(CLI::Range(0, Model::kMaxSequenceLength))
        ->capture_default_str();
  }

  SessionOptions ToOptions() const {
    SessionOptions options;
    options.head_mode = mode == "carried" ? HeadMode::kCarriedState : HeadMode::kSlidingWindow;
    options.window_length = window;
    return options;
  }
};

struct KernelFlags {
  std::string kernels = "auto";
  int threads = 1;

  void AddTo(CLI::App* command) {
    command->add_option("--kernels", kernels, "kernel table: " + host::KernelNamesHelp())->capture_default_str();
    command->add_option("--threads", threads, "threads the kernels use, at most the cores this process may use")
        ->check(CLI::Range(1, 256))
        ->capture_default_str();
  }

  // Sets options->kernels and, for more than one thread, creates the pool options->workers points
  // to (the caller keeps it alive as long as the session). Throws std::invalid_argument for
  // kernels this build or CPU cannot run and for more threads than cores.
  std::unique_ptr<host::ThreadPool> Apply(SessionOptions* options) const {
    util::CheckedThreadCount("--threads", threads);  // more threads than cores only fight over them
    options->kernels = host::ChooseKernels(kernels);
    std::unique_ptr<host::ThreadPool> workers = host::MakeWorkers(threads);
    options->workers = workers.get();
    return workers;
  }
};

inline const char* HeadModeName(HeadMode mode) { return mode == HeadMode::kCarriedState ? "carried" : "window"; }

}  // namespace kestrel::tools

#endif  // KESTREL_TOOLS_CLI_SESSION_FLAGS_H_
