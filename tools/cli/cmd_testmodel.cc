// kestrel testmodel --arch googlenet|tiny --head fc|lstm --input 224 [--width 1.0] [--seed S]
//                   [--sequence-length L] [--fc-units N] [--lstm-units N] [--no-packed-weights]
//                   [--input-resample bilinear|area] [--c-array FILE.c [--c-array-name NAME]] --out FILE
//
// Writes a valid model with random weights and realistic activations
// (trainer/model_file/random_model.h says how), atomically.
#include <chrono>
#include <cstdio>
#include <memory>
#include <string>

#include "tools/cli/c_array_flags.h"
#include "tools/cli/commands.h"
#include "trainer/data/input_config.h"
#include "trainer/model_file/model_file.h"
#include "trainer/model_file/random_model.h"
#include "trainer/util/output_paths.h"

namespace kestrel::tools {
namespace {

struct TestModelFlags {
  std::string arch = "googlenet";
  std::string head = "lstm";
  std::string resample = "bilinear";
  std::string out;
  CArrayFlags c_array;
  model_file::RandomModelOptions options;
};

int GenerateRandomModel(const TestModelFlags& flags) {
  // Both outputs checked before either is written.
  util::RequireOutputsApartFromInputs({{"--out", flags.out}, {"--c-array", flags.c_array.path}}, {});
  util::RequireWritableOutputs({{"--out", flags.out}, {"--c-array", flags.c_array.path}});
  model_file::RandomModelOptions options = flags.options;
  options.arch = model_file::ParseRandomModelArch(flags.arch);
  options.head = model_file::ParseRandomModelHead(flags.head);
  options.resample = data::ParseResampleFilter(flags.resample);
  const auto start = std::chrono::steady_clock::now();
  const std::vector<uint8_t> bytes = model_file::GenerateRandomModel(options);
  model_file::WriteFileAtomically(flags.out, bytes);
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  std::printf("%s: %s %s head, input %d, width %g, seed %u: %zu bytes in %.2f s\n", flags.out.c_str(),
              flags.arch.c_str(), flags.head.c_str(), options.input_size, options.width, options.seed, bytes.size(),
              seconds);
  if (flags.c_array.asked()) {
    flags.c_array.Write(bytes.data(), bytes.size());
    std::printf("%s: the same bytes as the C array %s\n", flags.c_array.path.c_str(), flags.c_array.symbol.c_str());
  }
  return 0;
}

}  // namespace

void AddTestModelCommand(CLI::App& app) {
  auto flags = std::make_shared<TestModelFlags>();
  CLI::App* command =
      app.add_subcommand("testmodel", "Generate a valid model with random weights and realistic activations");
  command->add_option("--arch", flags->arch, "backbone: googlenet (Inception v1) or tiny")
      ->check(CLI::IsMember({"googlenet", "tiny"}))
      ->capture_default_str();
  command->add_option("--head", flags->head, "head: fc (FC + ReLU) or lstm (two LSTM cells)")
      ->check(CLI::IsMember({"fc", "lstm"}))
      ->capture_default_str();
  command->add_option("--input", flags->options.input_size, "input width and height")
      ->check(CLI::Range(1, 4096))
      ->capture_default_str();
  command->add_option("--width", flags->options.width, "channel width multiplier")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  command->add_option("--seed", flags->options.seed, "random seed")->capture_default_str();
  command
      ->add_option("--sequence-length", flags->options.sequence_length,
                   "frames per window in training (0: 1 for fc, 5 for lstm)")
      ->check(CLI::Range(0, 1024))
      ->capture_default_str();
  command->add_option("--fc-units", flags->options.fc_units, "units of the FC head's hidden layer")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  command->add_option("--lstm-units", flags->options.lstm_units, "units of each LSTM cell")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  command->add_flag("!--no-packed-weights", flags->options.packed_weights,
                    "store no packed weight copies (smaller file; the optimised kernels then run the reference code "
                    "for conv, FC and LSTM)");
  flags->c_array.AddTo(command);
  command
      ->add_option("--input-resample", flags->resample,
                   "the input spec's resampling: bilinear or area (box average on axes reduced by more than 2)")
      ->check(CLI::IsMember({"bilinear", "area"}))
      ->capture_default_str();
  command->add_option("--out", flags->out, "model file to write")->required();
  command->callback([flags] { ExitCode() = GenerateRandomModel(*flags); });
}

}  // namespace kestrel::tools
