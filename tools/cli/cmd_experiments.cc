// kestrel experiments: the paper's ablation grid on one dataset, as a resumable set of training
// runs and a report (trainer/experiments/runner.h).
#include <cstdio>
#include <fstream>
#include <memory>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "tools/cli/commands.h"
#include "trainer/experiments/runner.h"
#include "trainer/util/output_paths.h"

namespace kestrel::tools {
namespace {

struct ExperimentsArgs {
  experiments::ExperimentOptions options;
  std::string data, out;
  std::vector<uint64_t> seeds = {1, 2};
  bool json_output = false;
};

// The invocation with every option spelled out, for the report: it repeats this run exactly.
std::string CommandLine(const ExperimentsArgs& args) {
  std::string line = "kestrel experiments --data " + args.data + " --grid " + args.options.grid + " --out " + args.out +
                     " --budget " + args.options.budget + " --seeds ";
  for (size_t i = 0; i < args.seeds.size(); ++i) line += (i ? "," : "") + std::to_string(args.seeds[i]);
  if (args.options.threads > 0) line += " --threads " + std::to_string(args.options.threads);
  line += " --workers " + std::to_string(args.options.workers);
  if (!args.options.pretrained.empty()) line += " --pretrained " + args.options.pretrained;
  return line;
}

void RunExperimentsCommand(ExperimentsArgs& args) {
  util::RequireOwnOutputFolder({"--out", args.out}, "runs", "experiment");  // or one to go on with
  args.options.data = args.data;
  args.options.out = args.out;
  args.options.seeds = args.seeds;
  args.options.command_line = CommandLine(args);
  const experiments::ExperimentResult result = experiments::RunExperiments(args.options);
  if (args.json_output) {
    std::ifstream in(result.report_json);
    std::printf("%s\n", nlohmann::json::parse(in).dump(2).c_str());
  } else {
    std::printf("%-28s %-8s %12s %14s\n", "run", "state", "position (m)", "orientation");
    for (const auto& r : result.runs) {
      if (r.outcome == "finished") {
        std::printf("%-28s %-8s %12.3f %10.2f deg\n", r.name.c_str(), r.state.c_str(), r.test.median_position_m,
                    r.test.median_orientation_deg);
      } else {
        std::printf("%-28s %-8s %s\n", r.name.c_str(), r.state.c_str(), r.outcome.c_str());
      }
    }
    std::printf("wrote %s and %s\n", result.report_md.c_str(), result.report_json.c_str());
  }
  if (result.int8.contains("mismatched_values") && result.int8["mismatched_values"].get<int64_t>() != 0) {
    std::fprintf(stderr, "kestrel experiments: the int8 runtime differs from the integer reference (%lld values)\n",
                 static_cast<long long>(result.int8["mismatched_values"].get<int64_t>()));
    ExitCode() = 2;
  }
}

}  // namespace

void AddExperimentsCommand(CLI::App& app) {
  auto args = std::make_shared<ExperimentsArgs>();
  CLI::App* cmd = app.add_subcommand(
      "experiments",
      "Train the paper's ablations (crop vs whole view, rotation augmentation, FC vs LSTM head, all three) on a "
      "dataset, export the final model to int8, and write OUT/report.md and OUT/report.json; finished runs are "
      "skipped and interrupted ones resumed");
  cmd->add_option("--data", args->data, "Dataset folder (7-Scenes, Cambridge or pose list)")->required();
  cmd->add_option("--out", args->out, "Folder for the runs, the final model and the report")->required();
  cmd->add_option(
         "--grid", args->options.grid,
         "paper (tables 1-5), views (the paper's final row with 3-D rotations and depth views) or smoke (two runs)")
      ->capture_default_str();
  cmd->add_option("--budget", args->options.budget,
                  "small (2 cores, 2 hours), cpu (the cpu preset: schedule, validation, best.pt; ~20 min a run), full "
                  "(224, width 1) or smoke")
      ->capture_default_str();
  cmd->add_option("--seeds", args->seeds, "Seeds of the headline runs; the first one seeds every run")
      ->delimiter(',')
      ->capture_default_str();
  cmd->add_option("--threads", args->options.threads, "libtorch threads per run (default: every core)");
  cmd->add_option("--workers", args->options.workers, "Loader threads per run")->capture_default_str();
  cmd->add_option("--pretrained", args->options.pretrained, "ImageNet GoogLeNet for every run (.onnx or .caffemodel)");
  cmd->add_flag("--json", args->json_output, "Print report.json");
  cmd->callback([args] { RunExperimentsCommand(*args); });
}

}  // namespace kestrel::tools
