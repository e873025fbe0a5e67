// The report of `kestrel experiments`: OUT/report.md (the paper's tables with this data's numbers,
// the findings, training curves, trajectories, int8 vs float, repeatability, timings and the
// command lines) and OUT/report.json (the same numbers), plots under OUT/figures/.
//
// A table cell is the mean over the seeds run for that row, with the range over the seeds in
// brackets; an improvement is (reference - row) / reference of the means, in % (positive:
// better than the group's reference). A finding compares each headline row with its reference
// seed by seed and says whether it is better on every seed, on average only, or not at all.
#ifndef KESTREL_TRAINER_EXPERIMENTS_REPORT_H_
#define KESTREL_TRAINER_EXPERIMENTS_REPORT_H_

#include <filesystem>
#include <vector>

#include "trainer/experiments/grid.h"
#include "trainer/experiments/runner.h"

namespace kestrel::experiments {

struct ReportInput {
  const Grid& grid;  // with every best_length_of row resolved
  const Budget& budget;
  const ExperimentOptions& options;
  const ExperimentResult& result;
};

struct ReportFiles {
  std::filesystem::path markdown;
  std::filesystem::path json;
  std::vector<std::filesystem::path> figures;
};

// Throws std::runtime_error when a file cannot be written.
ReportFiles WriteReport(const ReportInput& input);

}  // namespace kestrel::experiments

#endif  // KESTREL_TRAINER_EXPERIMENTS_REPORT_H_
