// `kestrel export`: a trained run becomes a quantized Kestrel model file, its golden vectors,
// and a report of what the quantization did.
//
//   1. the float network from RUN_DIR's checkpoint (eval mode);
//   2. calibration: N real frames (windows of the run's sequence length for the LSTM head)
//      through the float network, every quantization point observed (calibration.h);
//   3. BatchNorm folded into the convolutions, weights int8 per output channel, biases int32,
//      one quantization for all four branches of an inception block (the concat), pools and the
//      global average pool keeping their input's; LSTM cells in the 8x8_16 scheme (hidden state
//      at 1/127, the cell state at the power-of-two scale its observed range needs), regressors
//      int32 (position 2^-16 m, orientation 2^-20);
//   4. the file built with ModelBuilder (verified by the runtime), metadata embedded, written
//      atomically;
//   5. golden vectors: the integer reference on the first frames of the calibration data, every
//      tensor of every frame (golden.h), checked against the runtime before they are written.
#ifndef KESTREL_TRAINER_EXPORT_EXPORTER_H_
#define KESTREL_TRAINER_EXPORT_EXPORTER_H_

#include <cstdint>
#include <filesystem>
#include <map>
#include <string>
#include <vector>

#include "kestrel/model.h"
#include "trainer/data/dataset.h"
#include "trainer/export/calibration.h"
#include "trainer/geometry/pose.h"
#include "trainer/train/checkpoint_files.h"

namespace kestrel::exporter {

struct ExportOptions {
  int calibration_frames = 200;
  CalibrationMethod calibration = CalibrationMethod::kPercentile;
  double percentile = 99.99;
  int golden_frames = 8;  // 0: no golden file
  int threads = 0;        // 0: every core
  bool progress = true;
  bool skip_bad = false;       // leave bad calibration frames out (data::LoadOptions::skip_bad)
  bool packed_weights = true;  // model_file::ModelBuilderOptions::packed_weights
  train::CheckpointChoice checkpoint = train::CheckpointChoice::kBest;  // which file of the run
  // Held-out frames (the calibration data's test split) the exported model runs on to fit the
  // pose covariance stored in the file; 0: none (the covariance stays unknown).
  int covariance_frames = 200;
};

// One quantization point as calibration saw it and as it was quantized.
struct QuantizationPoint {
  std::string name;
  float observed_min = 0;
  float observed_max = 0;
  float lo = 0;  // the chosen range
  float hi = 0;
  float scale = 0;
  int32_t zero_point = 0;
};

struct ExportReport {
  std::filesystem::path model_file;
  std::filesystem::path golden_file;      // empty without golden vectors
  std::filesystem::path checkpoint_file;  // what was exported: best.pt or checkpoint.pt
  size_t model_bytes = 0;
  int calibration_frames = 0;
  int golden_frames = 0;
  size_t skipped_items = 0;  // bad calibration frames left out (skip_bad)
  int clamped_biases = 0;    // biases clamped to keep the accumulator bound (should be 0)
  std::vector<QuantizationPoint> points;
  PoseVariances covariance;  // what the file carries (known = false without held-out frames)
};

// Largest |coordinate| a position may have (dataset.h: the loaders refuse labels beyond it).
using data::kMaxPositionCoordinate;

// Throws std::runtime_error naming the frame and the axis when a ground-truth position of
// `dataset` lies outside +-kMaxPositionCoordinate (the message says to recentre the coordinates).
void CheckPositionRange(const data::Dataset& dataset, const std::string& where);

// Variances of the errors of `predicted` poses against `truth` (same length, at least 1): per
// world axis the mean squared position error, per camera axis the mean squared component of the
// error rotation vector (the rotation taking the true orientation to the predicted one, in the
// camera's frame). Mean squares, not variances about the mean: a bias counts as uncertainty.
PoseVariances PoseErrorVariances(const std::vector<geometry::CameraPose>& predicted,
                                 const std::vector<geometry::CameraPose>& truth);

// The golden file beside a model: MODEL with the extension ".golden".
std::filesystem::path GoldenPathFor(const std::filesystem::path& model_file);

// Throws std::runtime_error naming the file, layer or frame at fault.
ExportReport ExportRun(const std::filesystem::path& run_dir, const std::filesystem::path& calibration_data,
                       const ExportOptions& options, const std::filesystem::path& model_file);

}  // namespace kestrel::exporter

#endif  // KESTREL_TRAINER_EXPORT_EXPORTER_H_
