// The session flags `kestrel inspect` and `kestrel run` share: --mode and --window.
#ifndef KESTREL_TOOLS_KESTREL_SESSION_FLAGS_H_
#define KESTREL_TOOLS_KESTREL_SESSION_FLAGS_H_

#include <CLI/CLI.hpp>
#include <string>

#include "kestrel/session.h"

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

inline const char* HeadModeName(HeadMode mode) { return mode == HeadMode::kCarriedState ? "carried" : "window"; }

}  // namespace kestrel::tools

#endif  // KESTREL_TOOLS_KESTREL_SESSION_FLAGS_H_
