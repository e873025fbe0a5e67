// kestrel train: trains PoseNet / the LSTM variant on a dataset folder (trainer/train/trainer.h).
//
// The configuration is TrainConfig's defaults, then --preset NAME (presets.h), then --config
// FILE.json, then the flags; each flag sets one key of train_config.h, so a config file and the
// flags say the same things.
// --world-size / --rank / --master (or torch's WORLD_SIZE, RANK, MASTER_ADDR, MASTER_PORT) make
// the process one rank of a data-parallel group (docs/distributed.md).
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <memory>
#include <string>

#include <nlohmann/json.hpp>

#include "tools/cli/commands.h"
#include "trainer/train/presets.h"
#include "trainer/train/trainer.h"
#include "trainer/util/output_paths.h"

namespace kestrel::tools {
namespace {

using nlohmann::json;

struct TrainArgs {
  std::string config_file;
  std::string preset;
  std::string out;
  std::string resume;
  bool resume_anyway = false;
  bool json_output = false;
  json flags = json::object();  // key of train_config.h -> value given on the command line
  train::DistributedFlags distributed;
};

const char* OutcomeName(train::TrainResult::Outcome outcome) {
  switch (outcome) {
    case train::TrainResult::Outcome::kFinished:
      return "finished";
    case train::TrainResult::Outcome::kReachedMaxSteps:
      return "reached_max_steps";
    case train::TrainResult::Outcome::kNonFiniteLoss:
      return "non_finite_loss";
    case train::TrainResult::Outcome::kStoppedEarly:
      return "stopped_early";
  }
  return "?";
}

json ResultJson(const train::TrainResult& r) {
  json j = {{"outcome", OutcomeName(r.outcome)},
            {"message", r.message},
            {"epochs_done", r.epochs_done},
            {"global_step", r.global_step},
            {"images_per_second", r.images_per_second},
            {"data_wait_share", r.data_wait_share},
            {"skipped_items", r.skipped_items}};
  if (r.train) j["train"] = eval::ToJson(*r.train);
  if (r.validation) j["validation"] = eval::ToJson(*r.validation);
  if (r.test) j["test"] = eval::ToJson(*r.test);
  if (r.best) {
    j["best"] = {{"epoch", r.best->epoch},
                 {"global_step", r.best->global_step},
                 {"val_median_position_m", r.best->val_position_m},
                 {"val_median_orientation_deg", r.best->val_orientation_deg},
                 {"val_score", r.best->val_score},
                 {"val_score_se", r.best->val_score_se},
                 {"test_median_position_m", r.best->test_position_m},
                 {"test_median_orientation_deg", r.best->test_orientation_deg}};
  }
  if (r.refit) {
    j["refit"] = {{"epoch", r.refit->epoch}};
    if (r.refit->train) j["refit"]["train"] = eval::ToJson(*r.refit->train);
    if (r.refit->test) j["refit"]["test"] = eval::ToJson(*r.refit->test);
  }
  return j;
}

// --name VALUE sets `key`.
template <typename T>
CLI::Option* KeyOption(CLI::App* cmd, TrainArgs* args, const std::string& name, const char* key,
                       const std::string& help) {
  return cmd->add_option_function<T>(
      name, [args, key](const T& value) { args->flags[key] = value; }, help);
}

// --name sets the boolean `key` to `value`.
void KeyFlag(CLI::App* cmd, TrainArgs* args, const std::string& name, const char* key, bool value,
             const std::string& help) {
  cmd->add_flag_callback(
      name, [args, key, value] { args->flags[key] = value; }, help);
}

void RunTrain(const TrainArgs& args) {
  const train::DistributedSettings distributed = train::ResolveDistributedSettings(args.distributed);
  // Rank 0 shows the group's progress and writes the run; the others train quietly.
  if (distributed.rank > 0) setenv("KESTREL_QUIET", "1", /*overwrite=*/1);
  train::TrainResult result;
  if (!args.resume.empty()) {
    if (!args.out.empty() || !args.config_file.empty() || !args.preset.empty()) {
      throw std::invalid_argument("--resume continues a run as configured: no --out, --config or --preset with it");
    }
    result = train::Resume(args.resume, args.flags, distributed, args.resume_anyway);
  } else {
    if (args.out.empty() && distributed.rank == 0) throw std::invalid_argument("give the run directory: --out RUN_DIR");
    train::TrainConfig config;
    if (!args.preset.empty()) {
      config = train::ApplyJson(config, train::PresetSettings(args.preset), "preset '" + args.preset + "'");
    }
    if (!args.config_file.empty()) {
      if (std::filesystem::is_directory(args.config_file)) {
        throw std::invalid_argument("--config " + args.config_file + " is a folder, not a JSON file");
      }
      std::ifstream in(args.config_file);
      if (!in) throw std::runtime_error("cannot read " + args.config_file);
      json file;
      try {
        file = json::parse(in);
      } catch (const json::exception& e) {  // a syntax error, or a number beyond double (1e999)
        throw std::invalid_argument(args.config_file + ": " + e.what());
      }
      config = train::ApplyJson(config, file, args.config_file);
    }
    config = train::ApplyJson(config, args.flags, "command line");
    util::RequireOutputsApartFromInputs({{"--out", args.out}}, {{"--data", config.data, /*folder_contents=*/true},
                                                                {"--config", args.config_file},
                                                                {"--pretrained", config.pretrained}});
    util::RequireOwnOutputFolder({"--out", args.out}, "config.json", "training run");
    result = train::Train(config, args.out, distributed);
  }
  if (args.json_output) {
    std::printf("%s\n", ResultJson(result).dump(2).c_str());
  } else {
    std::printf("%s\n%.1f images/s, data wait %.1f%% of step time\n", result.message.c_str(), result.images_per_second,
                100.0 * result.data_wait_share);
  }
  ExitCode() = result.outcome == train::TrainResult::Outcome::kNonFiniteLoss ? 3 : 0;
}

}  // namespace

void AddTrainCommand(CLI::App& app) {
  auto args = std::make_shared<TrainArgs>();
  CLI::App* cmd = app.add_subcommand("train", "Train a pose network on a dataset folder");
  TrainArgs* a = args.get();
  cmd->add_option("--out", a->out,
                  "Run directory for config, checkpoints, log and plots: a new or empty folder (or a run that "
                  "stopped before its first checkpoint)");
  std::string presets = "Named settings under --config and the flags:";
  for (const std::string& name : train::PresetNames())
    presets += " '" + name + "': " + train::PresetSummary(name) + ".";
  cmd->add_option("--preset", a->preset, presets);
  cmd->add_option("--config", a->config_file, "JSON file of training settings (keys as in config.json)");
  CLI::Option* resume =
      cmd->add_option("--resume", a->resume, "Continue the run in this directory exactly where it stopped");
  cmd->add_flag("--resume-anyway", a->resume_anyway,
                "With --resume: go on although the data gives other frames than the checkpoint was trained on, or "
                "the checkpoint's configuration differs from the run's config.json")
      ->needs(resume);
  cmd->add_flag("--json", a->json_output, "Print the result as JSON");
  // Data-parallel training (each flag wins over its environment variable).
  cmd->add_option_function<int>(
      "--world-size", [a](const int& n) { a->distributed.world_size = n; },
      "Processes training together (WORLD_SIZE; default 1)");
  cmd->add_option_function<int>(
      "--rank", [a](const int& r) { a->distributed.rank = r; },
      "This process's rank, 0..world size - 1; rank 0 writes the run (RANK)");
  cmd->add_option_function<std::string>(
      "--master", [a](const std::string& m) { a->distributed.master = m; },
      "Rank 0's HOST:PORT (MASTER_ADDR, MASTER_PORT; default 127.0.0.1:29500)");
  cmd->add_option_function<double>(
      "--dist-timeout", [a](const double& t) { a->distributed.timeout_s = t; },
      "Seconds the rendezvous and each collective wait for a silent peer (300)");
  cmd->add_option_function<std::string>(
      "--dist-backend", [a](const std::string& b) { a->distributed.backend = b; },
      "auto (NCCL on CUDA when built with it, else Gloo), gloo or nccl");

  KeyOption<std::string>(cmd, a, "--data", "data", "Dataset folder (7-Scenes, Cambridge or pose list)");
  KeyOption<std::string>(cmd, a, "--format", "format", "Dataset format: auto, 7scenes, cambridge, list");
  KeyFlag(cmd, a, "--skip-bad", "skip_bad", true,
          "Leave out frames with a bad label or image (each is named, with a count per reason) instead of failing");
  // Input.
  KeyOption<std::string>(cmd, a, "--input-mode", "input_mode", "whole-view (resize all, default) or crop");
  KeyOption<std::string>(cmd, a, "--input-resample", "input_resample",
                         "area (box average on each axis reduced by more than 2, default) or bilinear");
  cmd->add_option_function<int>(
      "--input-size",
      [a](const int& size) {
        a->flags["input_width"] = size;
        a->flags["input_height"] = size;
      },
      "Network input width and height (224)");
  KeyOption<int>(cmd, a, "--input-width", "input_width", "Network input width");
  KeyOption<int>(cmd, a, "--input-height", "input_height", "Network input height");
  KeyOption<std::string>(cmd, a, "--channel-order", "input_channel_order", "rgb, bgr or gray");
  KeyOption<double>(cmd, a, "--augment-rotation", "augment_rotation_deg",
                    "Add every training image rotated by U(-DEG, DEG) each epoch (paper: 20; 0 off)");
  KeyOption<double>(cmd, a, "--augment-pan", "augment_pan_deg",
                    "The rotated copy also pans the camera by U(-DEG, DEG) (homography K R K^-1; needs intrinsics)");
  KeyOption<double>(cmd, a, "--augment-tilt", "augment_tilt_deg",
                    "The rotated copy also tilts the camera by U(-DEG, DEG) (needs intrinsics)");
  KeyOption<std::string>(cmd, a, "--augment-fill", "augment_fill",
                         "Pixels a new view never saw: black (default), border (nearest known) or mean (colour)");
  KeyOption<int>(cmd, a, "--augment-views", "augment_views",
                 "Add N views per window and epoch from a moved camera, warped by the frames' depth (0 off)");
  KeyOption<double>(cmd, a, "--view-translation", "view_translation_m",
                    "Those views' camera moves up to M metres (uniform in a ball)");
  KeyOption<double>(cmd, a, "--view-rotation", "view_rotation_deg",
                    "... and turns by U(-DEG, DEG) in pan, tilt and roll");
  KeyFlag(cmd, a, "--view-fixate", "view_fixate", true,
          "... after first turning to keep looking at the point the frame's centre saw (its content seen again "
          "from elsewhere)");
  KeyOption<std::vector<double>>(cmd, a, "--intrinsics", "intrinsics",
                                 "FX,FY,CX,CY (pixels) of frames whose dataset has no camera-intrinsics.txt or "
                                 "cameras.json (Cambridge)")
      ->delimiter(',');
  KeyOption<int>(cmd, a, "--workers", "workers", "Loader threads");
  KeyOption<std::string>(cmd, a, "--crop-train", "crop_train",
                         "Crop mode's training crops: random (default) or centre (the paper's Table 1)");
  KeyOption<double>(cmd, a, "--val-fraction", "val_fraction",
                    "Hold out the last F of each training recording as a validation split: picks best.pt (0: none)");
  KeyOption<std::vector<std::string>>(cmd, a, "--val-recordings", "val_recordings",
                                      "Training recordings that are validation frames only (comma separated)")
      ->delimiter(',');
  KeyOption<int>(cmd, a, "--early-stop", "early_stop_patience",
                 "Stop after N evaluations without a better validation score (0: never)");
  KeyOption<std::string>(cmd, a, "--val-selection", "val_selection",
                         "Which validated epoch best.pt holds: lowest (the lowest score, default) or within-error "
                         "(the latest within one standard error of the lowest)");
  KeyFlag(cmd, a, "--refit", "refit", true,
          "Then train the same network again from step 0 on every training frame (the validation frames too) to "
          "best.pt's epoch: refit.pt, what eval and export use (twice the training time)");
  // Model.
  KeyOption<double>(cmd, a, "--width", "width_multiplier", "GoogLeNet width multiplier (1 = the real network)");
  KeyOption<std::string>(cmd, a, "--head", "head", "fc (PoseNet) or lstm (two LSTM cells)");
  KeyOption<int>(cmd, a, "--sequence-length", "sequence_length", "Frames per window (LSTM head): 1, 5, 10, 20");
  KeyOption<int>(cmd, a, "--sequence-stride", "sequence_stride", "Training windows start every N frames");
  KeyOption<int>(cmd, a, "--fc-features", "fc_features", "Width of the PoseNet FC layer (2048)");
  KeyOption<int>(cmd, a, "--lstm-hidden", "lstm_hidden", "Units of each LSTM cell (64)");
  KeyOption<double>(cmd, a, "--dropout", "dropout", "Dropout before the regressors (0.5)");
  KeyFlag(cmd, a, "--aux-heads", "aux_heads", true, "Train with PoseNet's auxiliary heads at inception4a/4d");
  KeyOption<double>(cmd, a, "--aux-loss-weight", "aux_loss_weight", "Weight of each auxiliary loss (0.3)");
  KeyFlag(cmd, a, "--loss-last-step", "loss_all_steps", false, "LSTM: loss on the last step of a window only");
  // Loss.
  KeyOption<std::string>(cmd, a, "--loss", "loss", "learnable (sx, sq trained) or beta");
  KeyOption<std::string>(cmd, a, "--loss-norm", "loss_norm", "l1 or l2");
  KeyOption<double>(cmd, a, "--beta", "beta", "Orientation weight of the beta loss");
  KeyOption<double>(cmd, a, "--sx-init", "sx_init", "Initial sx of the learnable loss (0)");
  KeyOption<double>(cmd, a, "--sq-init", "sq_init", "Initial sq of the learnable loss (-3)");
  // Optimiser.
  KeyOption<int>(cmd, a, "--batch", "batch_size", "Windows per batch (8)");
  KeyOption<int>(cmd, a, "--epochs", "epochs", "Epochs");
  KeyOption<double>(cmd, a, "--lr", "learning_rate", "Adam learning rate (1e-4)");
  KeyOption<double>(cmd, a, "--adam-beta1", "adam_beta1", "Adam beta1 (0.9)");
  KeyOption<double>(cmd, a, "--adam-beta2", "adam_beta2", "Adam beta2 (0.999)");
  KeyOption<double>(cmd, a, "--adam-eps", "adam_eps", "Adam epsilon (1e-8)");
  KeyOption<double>(
      cmd, a, "--weight-decay", "weight_decay",
      "Adam weight decay (L2) of the conv, LSTM and linear matrices; biases, BatchNorm and sx, sq are not decayed (0)");
  KeyOption<std::string>(cmd, a, "--lr-schedule", "lr_schedule",
                         "constant, cosine (down to --lr-final-ratio) or step (x --lr-step-gamma every "
                         "--lr-step-epochs)");
  KeyOption<int64_t>(cmd, a, "--lr-warmup", "lr_warmup_steps", "Steps of linear learning-rate warm-up (0)");
  KeyOption<double>(cmd, a, "--lr-final-ratio", "lr_final_ratio", "cosine: last step's rate over --lr (0.01)");
  KeyOption<int>(cmd, a, "--lr-step-epochs", "lr_step_epochs", "step: epochs between decays (10)");
  KeyOption<double>(cmd, a, "--lr-step-gamma", "lr_step_gamma", "step: factor of each decay (0.1)");
  KeyOption<double>(cmd, a, "--grad-clip", "grad_clip_norm", "Clip gradients to this global L2 norm (0: off)");
  KeyOption<uint64_t>(cmd, a, "--seed", "seed", "Seed of weights, batch order and augmentation");
  KeyFlag(cmd, a, "--deterministic", "deterministic", true, "Deterministic kernels only");
  KeyFlag(cmd, a, "--nchw", "channels_last", false,
          "Activations in NCHW memory instead of channels-last (slower on the CPU; the same values up to float "
          "rounding)");
  KeyOption<int64_t>(cmd, a, "--max-steps", "max_steps", "Stop after this many optimiser steps in all");
  KeyOption<int64_t>(cmd, a, "--stop-after-epoch", "stop_after_epoch",
                     "Stop after this epoch, the schedule still spanning --epochs (what a refit does)");
  KeyOption<int>(cmd, a, "--checkpoint-every", "checkpoint_every_steps",
                 "Also checkpoint every N steps (default: at the end of each epoch)");
  KeyOption<int>(cmd, a, "--eval-every", "eval_every_epochs", "Validation and test errors every N epochs (0: never)");
  // Engine and initialisation.
  KeyOption<int>(cmd, a, "--threads", "threads", "libtorch threads (default: every core)");
  KeyOption<std::string>(cmd, a, "--device", "device", "cpu, cuda or cuda:N");
  KeyOption<std::string>(cmd, a, "--pretrained", "pretrained",
                         "ImageNet GoogLeNet: .onnx (torchvision layout) or BVLC .caffemodel");
  KeyOption<std::string>(cmd, a, "--pretrained-prototxt", "pretrained_prototxt",
                         "deploy.prototxt of a .caffemodel (default: beside it)");
  KeyOption<std::vector<float>>(cmd, a, "--pretrained-mean", "pretrained_mean",
                                "Mean its weights expect: 3 values, file's channel order, pixels in [0, 1]")
      ->delimiter(',');
  KeyOption<std::vector<float>>(cmd, a, "--pretrained-std", "pretrained_std", "Std its weights expect: 3 values")
      ->delimiter(',');
  KeyOption<std::string>(cmd, a, "--pretrained-channel-order", "pretrained_channel_order",
                         "Channel order its weights expect: rgb or bgr");
  KeyFlag(cmd, a, "--pretrained-crop-5x5", "pretrained_crop_5x5", true,
          "Caffe: initialise the 3x3 '5x5' branches from the centre of BVLC's 5x5 kernels");
  cmd->callback([args] { RunTrain(*args); });
}

}  // namespace kestrel::tools
