// PNG plots, drawn with OpenCV, that a person reads at a glance: error curves per epoch (the
// paper's figure 2) and a top-down trajectory plot.
#ifndef KESTREL_TRAINER_EVAL_PLOTS_H_
#define KESTREL_TRAINER_EVAL_PLOTS_H_

#include <filesystem>
#include <limits>
#include <string>
#include <vector>

#include "trainer/geometry/pose.h"

namespace kestrel::eval {

// Median errors after one epoch; NaN where a value was not measured (it is left out).
struct EpochErrors {
  int epoch = 0;
  double train_position_m = 0;
  double train_orientation_deg = 0;
  double val_position_m = std::numeric_limits<double>::quiet_NaN();  // NaN: no validation split
  double val_orientation_deg = std::numeric_limits<double>::quiet_NaN();
  double test_position_m = 0;
  double test_orientation_deg = 0;
};

// Two panels side by side, median position error (m) and median orientation error (deg)
// against epoch, train, validation (where measured) and test curves each. Throws when there are no epochs or the file
// cannot be written.
void PlotErrorCurves(const std::vector<EpochErrors>& epochs, const std::filesystem::path& png,
                     const std::string& title);

// Camera centres seen from above: the two world axes along which the ground-truth centres
// spread most (the third, least spread, is taken as up), equal scale on both. Training truth,
// test truth, predictions, and a line from each test truth to its prediction. `predicted` is
// empty or as long as `test`. Throws when the file cannot be written.
void PlotTrajectory(const std::vector<geometry::CameraPose>& train, const std::vector<geometry::CameraPose>& test,
                    const std::vector<geometry::CameraPose>& predicted, const std::filesystem::path& png,
                    const std::string& title);

}  // namespace kestrel::eval

#endif  // KESTREL_TRAINER_EVAL_PLOTS_H_
