// kestrel compare: bit accuracy of the runtime against the integer reference, and both against
// the float network, on real frames.
#include <cstdio>
#include <limits>
#include <memory>
#include <string>

#include "tools/cli/commands.h"
#include "tools/host/kernel_choice.h"
#include "trainer/export/compare.h"
#include "trainer/util/cores.h"

namespace kestrel::tools {
namespace {

struct CompareArgs {
  exporter::CompareOptions options;
  std::string model, data, checkpoint, split = "test";
  std::string kernels = "auto";
  int kernel_threads = 1;
  bool json_output = false;
  bool all_layers = false;
};

void RunCompare(CompareArgs& args) {
  args.options.model_file = args.model;
  args.options.data = args.data;
  args.options.checkpoint = args.checkpoint;
  args.options.split = data::ParseSplit(args.split);
  args.options.progress = !args.json_output;
  args.options.kernels = host::ChooseKernels(args.kernels);
  util::CheckedThreadCount("--kernel-threads", args.kernel_threads);  // more threads than cores only fight
  const std::unique_ptr<host::ThreadPool> workers = host::MakeWorkers(args.kernel_threads);
  args.options.kernel_workers = workers.get();
  const exporter::CompareReport r = exporter::Compare(args.options);
  if (args.json_output) {
    std::printf("%s\n", exporter::ToJson(r).dump(2).c_str());
  } else {
    std::printf("bit accuracy: runtime (kernels %s, %d thread%s) vs integer reference, %d frames\n", r.kernels.c_str(),
                r.kernel_threads, r.kernel_threads == 1 ? "" : "s", r.frames);
    std::printf("  %-44s %12s %10s %8s\n", "layer", "values", "mismatched", "max LSB");
    for (const auto& layer : r.layers) {
      if (!args.all_layers && layer.mismatched_values == 0 && &layer != &r.layers.back()) continue;
      std::printf("  %-44s %12lld %10lld %8lld\n", layer.name.c_str(), static_cast<long long>(layer.values),
                  static_cast<long long>(layer.mismatched_values), static_cast<long long>(layer.max_abs_diff_lsb));
    }
    std::printf("  all %zu layers: %lld values, %lld mismatched, max %lld LSB%s\n", r.layers.size(),
                static_cast<long long>(r.compared_values), static_cast<long long>(r.mismatched_values),
                static_cast<long long>(r.max_abs_diff_lsb), args.all_layers ? "" : " (--all-layers lists every layer)");
    std::printf(
        "float parity: runtime vs float pose: position median %.4f m (max %.4f), orientation median %.3f deg "
        "(max %.3f)\n",
        r.float_vs_int_position_m_median, r.float_vs_int_position_m_max, r.float_vs_int_orientation_deg_median,
        r.float_vs_int_orientation_deg_max);
    auto ratio = [](double a, double b) { return b > 0 ? a / b : 0.0; };
    std::printf("errors on the %s split:        median position   median orientation\n", args.split.c_str());
    std::printf("  float                          %8.3f m          %8.2f deg\n", r.float_errors.median_position_m,
                r.float_errors.median_orientation_deg);
    std::printf("  int8 runtime                   %8.3f m          %8.2f deg\n", r.int_errors.median_position_m,
                r.int_errors.median_orientation_deg);
    std::printf("  int8 / float                   %8.3f x          %8.3f x\n",
                ratio(r.int_errors.median_position_m, r.float_errors.median_position_m),
                ratio(r.int_errors.median_orientation_deg, r.float_errors.median_orientation_deg));
  }
  if (r.mismatched_values != 0) {
    std::fprintf(stderr, "kestrel compare: %lld values differ between the runtime and the integer reference\n",
                 static_cast<long long>(r.mismatched_values));
    ExitCode() = 2;
  }
}

}  // namespace

void AddCompareCommand(CLI::App& app) {
  auto args = std::make_shared<CompareArgs>();
  CLI::App* cmd = app.add_subcommand(
      "compare",
      "Run the int8 runtime, the integer reference and the float network on the same real frames: per-layer bit "
      "accuracy (exit code 2 on any mismatch), runtime vs float poses, and the errors of both");
  cmd->add_option("--model", args->model, "Kestrel model file")->required();
  cmd->add_option("--data", args->data, "Dataset folder")->required();
  cmd->add_option("--checkpoint", args->checkpoint,
                  "Run directory of the float network (default: the model's metadata)");
  cmd->add_option("--split", args->split, "train, test or all")->capture_default_str();
  cmd->add_option("--frames", args->options.frames, "Frames to compare, from the start of the split (0: all)")
      ->check(CLI::Range(0, std::numeric_limits<int>::max()))
      ->capture_default_str();
  cmd->add_option("--threads", args->options.threads, "libtorch threads (default: every core)");
  cmd->add_option("--kernels", args->kernels, "the runtime's kernel table: " + host::KernelNamesHelp())
      ->capture_default_str();
  cmd->add_option("--kernel-threads", args->kernel_threads, "threads the runtime's kernels use")
      ->check(CLI::Range(1, 256))
      ->capture_default_str();
  cmd->add_flag("--all-layers", args->all_layers, "List every layer, not only those with mismatches");
  cmd->add_flag(
      "--skip-bad", args->options.skip_bad,
      "Leave out frames with a bad label or image (each is named, with a count per reason) instead of failing");
  cmd->add_flag("--json", args->json_output, "Print the report as JSON");
  cmd->callback([args] { RunCompare(*args); });
}

}  // namespace kestrel::tools
