// `kestrel experiments`: trains every run of a grid (grid.h), evaluates it, exports the final
// model to int8 and compares it with the float network, then writes the report (report.h).
//
// OUT/
//   runs/NAME/         one training run (train/trainer.h's run directory) plus experiment.json,
//                      written last: the run is finished (its test errors, timings, outcome)
//   final/NAME.kestrel the final model, int8 (export/exporter.h), with NAME.golden beside it
//   final/compare.json kestrel compare's report on the test split
//   figures/           the report's plots
//   report.md, report.json
//
// Idempotent and resumable: a run with experiment.json is skipped; one with a checkpoint but no
// experiment.json was interrupted and is resumed (train::Resume: the same result as an
// uninterrupted run); one without a checkpoint is started. A run folder whose config.json
// differs from what the grid plans (another budget or grid in the same OUT) is an error.
// The runs go in order: the first seed of every row whose variant is fixed, then the rows that
// take the best sequence length of a table, then the other seeds.
#ifndef KESTREL_TRAINER_EXPERIMENTS_RUNNER_H_
#define KESTREL_TRAINER_EXPERIMENTS_RUNNER_H_

#include <cstdint>
#include <filesystem>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "trainer/eval/metrics.h"
#include "trainer/experiments/grid.h"
#include "trainer/train/run_log.h"

namespace kestrel::experiments {

struct ExperimentOptions {
  std::filesystem::path data;
  std::filesystem::path out;
  std::string grid = "paper";
  std::string budget = "small";
  std::vector<uint64_t> seeds = {1, 2};
  int threads = 0;  // per run; 0: every core
  int workers = 1;
  std::string pretrained;
  std::string command_line;  // how this was invoked, for the report
};

// One finished (or diverged) run, as its experiment.json holds it.
struct RunRecord {
  std::string name;
  Variant variant;
  uint64_t seed = 0;
  std::string outcome;      // "finished", "non_finite_loss"
  std::string state;        // this invocation: "trained", "resumed", "skipped"
  eval::ErrorSummary test;  // the final checkpoint on the test split
  int64_t epochs = 0;
  int64_t global_step = 0;
  double train_seconds = 0;  // sum of the epochs' step times (log.csv), over every session
  double wall_seconds = 0;   // training + evaluation, in the session that finished the run
  double images_per_second = 0;
  std::string train_command;
  std::vector<train::LogRow> log;
};

// The fields of a run that experiment.json and report.json both hold: seed, outcome, epochs,
// global_step, train_seconds, wall_seconds, images_per_second, train_command and, for a
// finished run, the test errors. Each file adds how it names the run and its variant.
nlohmann::json RunOutcomeJson(const RunRecord& r);

struct ExperimentResult {
  std::vector<RunRecord> runs;              // in the order they were planned
  std::map<std::string, int> best_lengths;  // table id -> the LSTM length that did best
  eval::Baselines baselines;
  int64_t train_frames = 0;
  int64_t test_frames = 0;
  nlohmann::json int8;      // kestrel compare's report of the final model, plus its file and size
  double wall_seconds = 0;  // this invocation
  std::filesystem::path report_md;
  std::filesystem::path report_json;
};

// Throws std::invalid_argument for bad options or a run folder of another configuration, and
// std::runtime_error for data that cannot be read.
ExperimentResult RunExperiments(const ExperimentOptions& options);

}  // namespace kestrel::experiments

#endif  // KESTREL_TRAINER_EXPERIMENTS_RUNNER_H_
