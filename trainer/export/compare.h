// `kestrel compare`: the verification chain on real frames (docs/architecture.md).
//
//   trainer float (libtorch)  ~=  integer reference  ==  runtime
//
// For each frame of a dataset split, in order (the LSTM state or window reset at every new
// recording, as in training), the runtime and the integer reference run the same int8 input and
// every tensor they write is compared value by value; the float network predicts the same frames
// from its checkpoint. The report holds per-layer bit accuracy, runtime vs float pose
// differences, and the errors of both against the ground truth.
#ifndef KESTREL_TRAINER_EXPORT_COMPARE_H_
#define KESTREL_TRAINER_EXPORT_COMPARE_H_

#include <array>
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "kestrel/kernels/select.h"
#include "kestrel/worker_pool.h"
#include "trainer/data/dataset.h"
#include "trainer/eval/metrics.h"
#include "trainer/geometry/pose.h"

namespace kestrel::exporter {

struct CompareOptions {
  std::filesystem::path model_file;
  std::filesystem::path data;        // dataset folder
  std::filesystem::path checkpoint;  // run directory; empty: the one the model's metadata names
  data::Split split = data::Split::kTest;
  int frames = 0;  // 0: every frame of the split
  int threads = 0;
  kernels::KernelChoice kernels = kernels::KernelChoice::kAuto;  // the runtime's kernel table
  WorkerPool* kernel_workers = nullptr;                          // the runtime's threads (nullptr: one)
  bool progress = true;
  bool skip_bad = false;  // leave bad frames out (data::LoadOptions::skip_bad)
};

struct LayerAccuracy {
  std::string name;
  int tensor = 0;
  int64_t values = 0;  // compared over all frames
  int64_t mismatched_values = 0;
  int64_t max_abs_diff_lsb = 0;
};

struct CompareReport {
  int frames = 0;
  size_t skipped_items = 0;  // bad frames left out of the split (skip_bad)
  std::string kernels;       // the runtime's kernel table
  int kernel_threads = 1;
  std::vector<LayerAccuracy> layers;  // in tensor order
  int64_t compared_values = 0;
  int64_t mismatched_values = 0;
  int64_t max_abs_diff_lsb = 0;
  // Runtime pose vs float pose, per frame.
  double float_vs_int_position_m_median = 0;
  double float_vs_int_position_m_max = 0;
  double float_vs_int_orientation_deg_median = 0;
  double float_vs_int_orientation_deg_max = 0;
  // Both against the ground truth.
  eval::ErrorSummary float_errors;
  eval::ErrorSummary int_errors;
  // Per frame, in the split's order: the truth and both predictions.
  std::vector<geometry::CameraPose> truth;
  std::vector<geometry::CameraPose> float_poses;
  std::vector<geometry::CameraPose> int_poses;
  // The runtime's raw outputs per frame (Q15.16 metres, Q1.30 quaternion), before int_poses'
  // normalisation: what firmware-sim prints as raw_x ... raw_qz.
  std::vector<std::array<int32_t, 7>> int_raw;
};

// Throws std::runtime_error naming what could not be read or run.
CompareReport Compare(const CompareOptions& options);

// The report with the keys of `kestrel compare --json` (docs/export.md); "int_poses" holds the
// runtime's pose of every frame in the split's order (position, orientation w x y z, raw).
nlohmann::json ToJson(const CompareReport& report);

}  // namespace kestrel::exporter

#endif  // KESTREL_TRAINER_EXPORT_COMPARE_H_
