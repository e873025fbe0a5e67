// kestrel golden --model MODEL --out GOLDEN [--frames 6] [--seed 1] [--mode window|carried] [--window L]
// kestrel golden --model MODEL --replay GOLDEN [--kernels NAME] [--threads N] [--json]
//
// Golden vectors without data: the integer reference (trainer/integer_reference/integer_reference.h) runs
// deterministic inputs (golden.h, DeterministicInputs: the same bytes on every platform; frame 0
// a DeterministicCamera frame through the model's InputSpec) from a reset and stores every tensor
// it computed (schema/kestrel_golden.fbs). --replay pushes a golden file's frames through the
// runtime (the camera frame through Session::Push) and compares every tensor and the pose: exit
// code 2 on any difference. tests/fixtures/golden/ holds a committed pair made this way.
#include <cstdio>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "tools/cli/commands.h"
#include "tools/cli/session_flags.h"
#include "trainer/integer_reference/golden.h"
#include "trainer/model_file/model_file.h"
#include "trainer/util/output_paths.h"

namespace kestrel::tools {
namespace {

struct GoldenFlags {
  std::string model;
  std::string out;
  std::string replay;
  int frames = 6;
  uint32_t seed = 1;
  bool json = false;
  SessionFlags session;
  KernelFlags kernels;
};

std::vector<uint8_t> ReadModelBytes(const std::string& path) {
  const model_file::AlignedBytes file = model_file::ReadFileAligned(path);
  return std::vector<uint8_t>(file.data(), file.data() + file.size());
}

int Generate(const GoldenFlags& flags) {
  util::RequireOutputsApartFromInputs({{"--out", flags.out}}, {{"--model", flags.model}});
  util::RequireWritableOutputs({{"--out", flags.out}});
  const std::vector<uint8_t> model = ReadModelBytes(flags.model);
  const HeadMode mode = flags.session.mode == "carried" ? HeadMode::kCarriedState : HeadMode::kSlidingWindow;
  const integer_reference::GoldenSet golden =
      integer_reference::MakeDeterministicGolden(model, mode, flags.session.window, flags.frames, flags.seed);
  const std::vector<uint8_t> bytes = integer_reference::SerializeGolden(golden, model);
  model_file::WriteFileAtomically(flags.out, bytes);
  std::printf("%s: %d frames (%s, window %d) of %s, %zu bytes\n", flags.out.c_str(), flags.frames,
              flags.session.mode.c_str(), golden.window, flags.model.c_str(), bytes.size());
  return 0;
}

int Replay(const GoldenFlags& flags) {
  const std::vector<uint8_t> model = ReadModelBytes(flags.model);
  const model_file::AlignedBytes file = model_file::ReadFileAligned(flags.replay);
  const integer_reference::GoldenSet golden =
      integer_reference::ParseGolden(std::vector<uint8_t>(file.data(), file.data() + file.size()), model);
  SessionOptions options;
  const std::unique_ptr<host::ThreadPool> workers = flags.kernels.Apply(&options);
  const integer_reference::GoldenReplay r =
      integer_reference::ReplayGolden(model, golden, options.kernels, options.workers);
  if (flags.json) {
    const nlohmann::json out = {{"model", flags.model},
                                {"golden", flags.replay},
                                {"kernels", r.kernels},
                                {"threads", flags.kernels.threads},
                                {"frames", r.frames},
                                {"compared_values", r.compared_values},
                                {"mismatched_values", r.mismatched_values},
                                {"max_abs_diff", r.max_abs_diff},
                                {"first_mismatch", r.first_mismatch}};
    std::printf("%s\n", out.dump(2).c_str());
  } else {
    std::printf("%s on %s: kernels %s, %d thread%s: %d frames, %lld values compared, %lld mismatched%s%s\n",
                flags.replay.c_str(), flags.model.c_str(), r.kernels.c_str(), flags.kernels.threads,
                flags.kernels.threads == 1 ? "" : "s", r.frames, static_cast<long long>(r.compared_values),
                static_cast<long long>(r.mismatched_values),
                r.first_mismatch.empty() ? "" : "; first: ", r.first_mismatch.c_str());
  }
  return r.mismatched_values == 0 ? 0 : 2;
}

}  // namespace

void AddGoldenCommand(CLI::App& app) {
  auto flags = std::make_shared<GoldenFlags>();
  CLI::App* command = app.add_subcommand(
      "golden",
      "Write golden vectors of a model on deterministic inputs (integer reference), or replay a golden file on the "
      "runtime (exit code 2 on any difference)");
  command->add_option("--model", flags->model, "model file (.kestrel)")->required();
  CLI::Option* out = command->add_option("--out", flags->out, "golden file to write");
  CLI::Option* replay = command->add_option("--replay", flags->replay, "golden file to replay on the runtime");
  out->excludes(replay);
  command->add_option("--frames", flags->frames, "frames, pushed in order from a reset")
      ->check(CLI::Range(1, 1000))
      ->capture_default_str();
  command->add_option("--seed", flags->seed, "seed of the inputs (std::mt19937)")->capture_default_str();
  command->add_flag("--json", flags->json, "print the replay as JSON");
  flags->session.AddTo(command);
  flags->kernels.AddTo(command);
  command->callback([flags, out, replay] {
    if (out->count() == 0 && replay->count() == 0) throw CLI::RequiredError("--out or --replay");
    ExitCode() = out->count() > 0 ? Generate(*flags) : Replay(*flags);
  });
}

}  // namespace kestrel::tools
