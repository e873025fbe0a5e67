// RUN_DIR/log.csv, the per-epoch log of a training run (trainer.h): written by the trainer, read
// back by a resumed run, `kestrel eval` and the experiment reports. No libtorch here.
//
// Columns: epoch, global_step, train_loss, train_median_position_m, train_median_orientation_deg,
// val_median_position_m, val_median_orientation_deg, val_score, val_score_se, test_median_position_m,
// test_median_orientation_deg, test_mean_position_m, test_mean_orientation_deg, learning_rate,
// seconds, images_per_second, data_wait_share, sx, sq. Row 0 holds the untrained network's
// validation and test errors; an empty cell is a value that was not measured. Columns are read by
// name: a log of an older trainer (without the validation columns) reads with them empty.
#ifndef KESTREL_TRAINER_TRAIN_RUN_LOG_H_
#define KESTREL_TRAINER_TRAIN_RUN_LOG_H_

#include <cstdint>
#include <filesystem>
#include <limits>
#include <vector>

#include "trainer/eval/plots.h"

namespace kestrel::train {

constexpr double kNotMeasured = std::numeric_limits<double>::quiet_NaN();

// One row of log.csv; NaN where nothing was measured (an empty cell).
struct LogRow {
  int64_t epoch = 0;  // epochs completed
  int64_t global_step = 0;
  double seconds = kNotMeasured;  // training time of the epoch
  double train_loss = kNotMeasured;
  double train_position_m = kNotMeasured;
  double train_orientation_deg = kNotMeasured;
  double val_position_m = kNotMeasured;  // validation split (median)
  double val_orientation_deg = kNotMeasured;
  double val_score = kNotMeasured;     // eval::SelectionScore: what picks best.pt
  double val_score_se = kNotMeasured;  // its standard error (eval::SelectionScoreStandardError)
  double test_position_m = kNotMeasured;
  double test_orientation_deg = kNotMeasured;
  double test_mean_position_m = kNotMeasured;
  double test_mean_orientation_deg = kNotMeasured;
  double learning_rate = kNotMeasured;  // at the epoch's last step
  double images_per_second = kNotMeasured;
  double data_wait_share = kNotMeasured;
  double sx = kNotMeasured;
  double sq = kNotMeasured;
};

class RunLog {
 public:
  explicit RunLog(std::filesystem::path path);

  // A new log with its header.
  void Create();
  // Reads the log, keeping the rows of the first `epochs` epochs (a resumed run redoes the rows
  // written after its checkpoint). Throws std::runtime_error naming the file (and line).
  void Load(int64_t epochs);
  void Append(const LogRow& row);
  // Writes the rows held now over the file.
  void Rewrite();

  const std::vector<LogRow>& rows() const { return rows_; }

 private:
  std::filesystem::path path_;
  std::vector<LogRow> rows_;
};

// Every row of a log.csv.
std::vector<LogRow> ReadRunLog(const std::filesystem::path& log_csv);

// The median errors per epoch, for eval::PlotErrorCurves.
std::vector<eval::EpochErrors> ErrorCurves(const std::vector<LogRow>& rows);

}  // namespace kestrel::train

#endif  // KESTREL_TRAINER_TRAIN_RUN_LOG_H_
