// kestrel eval: a trained run's errors on a split, per frame and summarised, with plots.
#include <cstdio>
#include <memory>
#include <string>

#include "tools/cli/commands.h"
#include "trainer/train/trainer.h"

namespace kestrel::tools {
namespace {

struct EvalArgs {
  train::EvalOptions options;
  std::string split = "test";
  std::string checkpoint = "best";
  bool json_output = false;
};

void RunEval(EvalArgs& args) {
  args.options.split = train::ParseEvalSplit(args.split);
  args.options.checkpoint = train::ParseCheckpointChoice(args.checkpoint);
  const train::EvalResult result = train::Evaluate(args.options);
  const eval::ErrorSummary& s = result.summary;
  if (args.json_output) {
    nlohmann::json j = eval::ToJson(s);
    j["split"] = args.split;
    j["checkpoint"] = result.checkpoint_file.filename().string();
    j["epochs_trained"] = result.epochs_trained;
    j["skipped_items"] = result.skipped_items;
    for (const auto& file : result.files) j["files"].push_back(file.string());
    j["shared_offset"] = eval::ToJson(result.shared_offset);
    if (result.baselines) j["baselines"] = eval::ToJson(*result.baselines);
    if (result.baselines_trained_on) j["baselines_trained_on"] = eval::ToJson(*result.baselines_trained_on);
    std::printf("%s\n", j.dump(2).c_str());
    return;
  }
  std::printf("%s split, %lld frames, %s after %lld epochs\n", args.split.c_str(), static_cast<long long>(s.frames),
              result.checkpoint_file.filename().c_str(), static_cast<long long>(result.epochs_trained));
  std::printf("  median  %.3f m  %.2f deg\n  mean    %.3f m  %.2f deg\n", s.median_position_m, s.median_orientation_deg,
              s.mean_position_m, s.mean_orientation_deg);
  std::printf("  within (0.25 m, 2 deg) %.1f%%, (0.5 m, 5 deg) %.1f%%, (5 m, 10 deg) %.1f%%\n",
              100 * s.within_025m_2deg, 100 * s.within_05m_5deg, 100 * s.within_5m_10deg);
  const eval::SharedOffset& offset = result.shared_offset;
  std::printf("  shared offset: %.3f m (x %+.3f  y %+.3f  z %+.3f) and %.2f deg; without it median %.3f m  %.2f deg\n",
              offset.position_m.norm(), offset.position_m.x(), offset.position_m.y(), offset.position_m.z(),
              geometry::OrientationErrorDeg(offset.orientation, Eigen::Quaterniond::Identity()),
              offset.without.median_position_m, offset.without.median_orientation_deg);
  if (result.baselines) {
    for (const auto& [name, b] : {std::pair{"mean training pose", result.baselines->mean_pose},
                                  std::pair{"nearest thumbnail", result.baselines->nearest_thumbnail}}) {
      std::printf("  baseline, %s: median %.3f m  %.2f deg\n", name, b.median_position_m, b.median_orientation_deg);
    }
    const eval::ErrorSummary& bound = result.baselines->nearest_pose_bound;
    std::printf("  bound, nearest training pose (chosen with the true pose): median %.3f m  %.2f deg\n",
                bound.median_position_m, bound.median_orientation_deg);
  }
  if (result.baselines_trained_on) {
    const eval::ErrorSummary& b = result.baselines_trained_on->nearest_thumbnail;
    std::printf(
        "  baseline, nearest thumbnail among the frames the network trained on (its validation frames "
        "left out): median %.3f m  %.2f deg\n",
        b.median_position_m, b.median_orientation_deg);
  }
  for (const auto& file : result.files) std::printf("  wrote %s\n", file.c_str());
}

}  // namespace

void AddEvalCommand(CLI::App& app) {
  auto args = std::make_shared<EvalArgs>();
  CLI::App* cmd = app.add_subcommand("eval", "Evaluate a trained run on a split of its (or another) dataset");
  cmd->add_option("--checkpoint", args->options.run_dir, "Run directory (holds checkpoint.pt, best.pt, refit.pt)")
      ->required();
  cmd->add_option("--use", args->checkpoint, kCheckpointChoiceHelp)->capture_default_str();
  cmd->add_option("--data", args->options.data, "Dataset folder (default: the run's)");
  cmd->add_option("--split", args->split,
                  "train, test, all, or val: the frames the run held out of its training split for validation "
                  "(what chose best.pt)")
      ->capture_default_str();
  cmd->add_option("--device", args->options.device, "cpu, cuda or cuda:N (default: the run's)");
  cmd->add_option("--threads", args->options.threads, "libtorch threads (default: every core)");
  cmd->add_flag(
      "--skip-bad", args->options.skip_bad,
      "Leave out frames with a bad label or image (each is named, with a count per reason) instead of failing");
  cmd->add_flag("--baselines", args->options.baselines,
                "Also the mean training pose and the nearest training thumbnail on the same frames (what a "
                "network must beat), and the bound of the nearest training pose (chosen with the true pose: what "
                "no answer from the training poses can beat)");
  cmd->add_flag("--json", args->json_output, "Print the summary as JSON");
  cmd->callback([args] { RunEval(*args); });
}

}  // namespace kestrel::tools
