// kestrel export: a trained run becomes an int8 Kestrel model file with golden vectors.
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <limits>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include <nlohmann/json.hpp>

#include "tools/cli/c_array_flags.h"
#include "tools/cli/commands.h"
#include "trainer/export/exporter.h"
#include "trainer/model_file/model_file.h"
#include "trainer/onnx/onnx_export.h"
#include "trainer/train/checkpoint_files.h"
#include "trainer/util/output_paths.h"

namespace kestrel::tools {
namespace {

struct ExportArgs {
  std::string run_dir;
  std::string calibration_data;
  std::string out;
  std::string calibration = "percentile";
  std::string onnx_float;
  std::string onnx_qdq;
  CArrayFlags c_array;
  exporter::ExportOptions options;
  std::string checkpoint = "best";
  bool json_output = false;
};

// The exported model in other forms, from the file just written (read once): ONNX for other
// runtimes (trainer/onnx/onnx_export.h) and a C array for firmware. Returns file name by key.
nlohmann::json WriteCopies(const ExportArgs& args) {
  nlohmann::json copies;
  if (args.onnx_float.empty() && args.onnx_qdq.empty() && !args.c_array.asked()) return copies;
  const model_file::AlignedBytes file = model_file::ReadFileAligned(args.out);
  const std::vector<uint8_t> bytes(file.data(), file.data() + file.size());
  for (const auto& [path, flavour] : {std::pair{args.onnx_float, onnx_export::OnnxFlavour::kFloat},
                                      std::pair{args.onnx_qdq, onnx_export::OnnxFlavour::kQdq}}) {
    if (path.empty()) continue;
    onnx_export::WriteOnnx(bytes, flavour, path);
    copies[std::string("onnx_") + onnx_export::OnnxFlavourName(flavour)] = path;
  }
  if (args.c_array.asked()) {
    args.c_array.Write(file.data(), file.size());
    copies["c_array"] = args.c_array.path;
  }
  return copies;
}

// The run's own files and the calibration data are what export reads; the model, its golden
// file and its copies are what it writes, all checked before the first is written.
void CheckOutputsBeforeWriting(const ExportArgs& args) {
  const std::filesystem::path run = args.run_dir;
  const std::vector<util::FlagPath> outputs = {
      {"--out", args.out},
      {"the golden file of --out",
       args.options.golden_frames > 0 ? exporter::GoldenPathFor(args.out) : std::filesystem::path()},
      {"--onnx", args.onnx_float},
      {"--onnx-qdq", args.onnx_qdq},
      {"--c-array", args.c_array.path}};
  util::RequireOutputsApartFromInputs(outputs, {{"--checkpoint", run},
                                                {"--checkpoint's checkpoint.pt", train::CheckpointPath(run)},
                                                {"--checkpoint's best.pt", train::BestCheckpointPath(run)},
                                                {"--checkpoint's refit.pt", train::RefitCheckpointPath(run)},
                                                {"--checkpoint's config.json", run / "config.json"},
                                                {"--checkpoint's log.csv", run / "log.csv"},
                                                {"--calib-data", args.calibration_data, /*folder_contents=*/true}});
  util::RequireWritableOutputs(outputs);
}

void RunExport(ExportArgs& args) {
  CheckOutputsBeforeWriting(args);
  args.options.calibration = exporter::ParseCalibrationMethod(args.calibration);
  args.options.progress = !args.json_output;
  args.options.checkpoint = train::ParseCheckpointChoice(args.checkpoint);
  const exporter::ExportReport report =
      exporter::ExportRun(args.run_dir, args.calibration_data, args.options, args.out);
  const nlohmann::json copies = WriteCopies(args);
  if (args.json_output) {
    nlohmann::json j = copies;
    j["model"] = report.model_file.string();
    j["model_bytes"] = report.model_bytes;
    j["checkpoint"] = report.checkpoint_file.string();
    j["golden"] = report.golden_file.string();
    j["golden_frames"] = report.golden_frames;
    j["calibration_method"] = args.calibration;
    j["calibration_frames"] = report.calibration_frames;
    j["skipped_items"] = report.skipped_items;
    j["clamped_biases"] = report.clamped_biases;
    if (report.covariance.known) {
      const PoseVariances& v = report.covariance;
      j["covariance"] = {{"position_variance_m2", {v.position[0], v.position[1], v.position[2]}},
                         {"orientation_variance_rad2", {v.orientation[0], v.orientation[1], v.orientation[2]}},
                         {"held_out_frames", v.held_out_frames}};
    }
    for (const auto& p : report.points) {
      j["quantization"].push_back({{"name", p.name},
                                   {"observed_min", p.observed_min},
                                   {"observed_max", p.observed_max},
                                   {"lo", p.lo},
                                   {"hi", p.hi},
                                   {"scale", p.scale},
                                   {"zero_point", p.zero_point}});
    }
    std::printf("%s\n", j.dump(2).c_str());
    return;
  }
  std::printf("%-40s %10s %10s %10s %10s %10s %5s\n", "quantization point", "seen min", "seen max", "lo", "hi", "scale",
              "zp");
  for (const auto& p : report.points) {
    std::printf("%-40s %10.4f %10.4f %10.4f %10.4f %10.6f %5d\n", p.name.c_str(), p.observed_min, p.observed_max, p.lo,
                p.hi, p.scale, p.zero_point);
  }
  std::printf("wrote %s (%zu bytes) from %s, calibrated on %d frames (%s)\n", report.model_file.c_str(),
              report.model_bytes, report.checkpoint_file.c_str(), report.calibration_frames, args.calibration.c_str());
  if (report.covariance.known) {
    const PoseVariances& v = report.covariance;
    std::printf(
        "pose covariance from %d held-out frames: position sd %.3f %.3f %.3f m, orientation sd %.2f %.2f %.2f deg\n",
        v.held_out_frames, std::sqrt(v.position[0]), std::sqrt(v.position[1]), std::sqrt(v.position[2]),
        std::sqrt(v.orientation[0]) * 180 / M_PI, std::sqrt(v.orientation[1]) * 180 / M_PI,
        std::sqrt(v.orientation[2]) * 180 / M_PI);
  }
  if (!report.golden_file.empty()) {
    std::printf("wrote %s: %d golden frames, the runtime matches them bit for bit\n", report.golden_file.c_str(),
                report.golden_frames);
  }
  for (const auto& [key, path] : copies.items())
    std::printf("wrote %s (%s)\n", path.get<std::string>().c_str(), key.c_str());
  if (report.clamped_biases > 0)
    std::printf("warning: %d biases clamped to the accumulator bound\n", report.clamped_biases);
}

}  // namespace

void AddExportCommand(CLI::App& app) {
  auto args = std::make_shared<ExportArgs>();
  CLI::App* cmd = app.add_subcommand(
      "export",
      "Quantize a trained run into an int8 Kestrel model: BatchNorm folded, per-channel int8 weights, activation "
      "ranges calibrated on real frames, golden vectors beside the model (MODEL.golden)");
  cmd->add_option("--checkpoint", args->run_dir, "Run directory (holds checkpoint.pt, best.pt, refit.pt)")->required();
  cmd->add_option("--use", args->checkpoint, kCheckpointChoiceHelp)->capture_default_str();
  cmd->add_option("--calib-data", args->calibration_data, "Dataset whose train split calibrates the ranges")
      ->required();
  cmd->add_option("--out", args->out, "Model file to write (atomically)")->required();
  cmd->add_option("--calib-frames", args->options.calibration_frames, "Calibration frames")->capture_default_str();
  cmd->add_option("--calibration", args->calibration, "Range method: minmax, percentile or mse (docs/export.md)")
      ->capture_default_str();
  cmd->add_option("--percentile", args->options.percentile, "Percentile for --calibration percentile")
      ->capture_default_str();
  cmd->add_option("--covariance-frames", args->options.covariance_frames,
                  "Held-out frames (the calibration data's test split) that fit the pose covariance stored in the "
                  "model (0: none, the covariance stays unknown)")
      ->check(CLI::Range(0, std::numeric_limits<int>::max()))
      ->capture_default_str();
  cmd->add_option("--golden", args->options.golden_frames, "Golden frames to store beside the model (0: none)")
      ->capture_default_str();
  cmd->add_option("--onnx", args->onnx_float, "Also write the model as float ONNX (the dequantized network)");
  cmd->add_option("--onnx-qdq", args->onnx_qdq, "Also write it as QDQ int8 ONNX with Kestrel's scales");
  args->c_array.AddTo(cmd);
  cmd->add_option("--threads", args->options.threads, "libtorch threads (default: every core)");
  cmd->add_flag("--skip-bad", args->options.skip_bad,
                "Leave out calibration frames with a bad label or image (each is named) instead of failing");
  cmd->add_flag("!--no-packed-weights", args->options.packed_weights,
                "Store no packed weight copies (smaller file for flash; the optimised kernels then run the "
                "reference code for conv, FC and LSTM)");
  cmd->add_flag("--json", args->json_output, "Print the report as JSON");
  cmd->callback([args] { RunExport(*args); });
}

}  // namespace kestrel::tools
