#include "trainer/experiments/runner.h"

#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <set>
#include <stdexcept>

#include "trainer/data/dataset.h"
#include "trainer/experiments/report.h"
#include "trainer/export/compare.h"
#include "trainer/export/exporter.h"
#include "trainer/train/trainer.h"
#include "trainer/util/atomic_file.h"
#include "trainer/util/progress.h"

namespace kestrel::experiments {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;
using Clock = std::chrono::steady_clock;

// Keys of a run's config.json that may differ between invocations without changing the run
// (train::Resume accepts them as overrides).
const std::set<std::string> kEnvironmentKeys = {
    "threads", "workers", "data", "device", "max_steps", "checkpoint_every_steps", "eval_every_epochs"};

double SecondsSince(Clock::time_point start) { return std::chrono::duration<double>(Clock::now() - start).count(); }

std::string Duration(double seconds) {
  if (!std::isfinite(seconds) || seconds < 0) return "?";
  const long s = std::lround(seconds);
  char text[32];
  std::snprintf(text, sizeof(text), "%ld:%02ld:%02ld", s / 3600, s / 60 % 60, s % 60);
  return text;
}

json ReadJson(const fs::path& file) {
  std::ifstream in(file);
  if (!in) throw std::runtime_error("cannot read " + file.string());
  try {
    return json::parse(in);
  } catch (const json::exception& e) {
    throw std::runtime_error(file.string() + ": " + e.what());
  }
}

// util/atomic_file.h: a crash never leaves half a file, a failure no temporary.
void WriteJsonAtomically(const fs::path& file, const json& j) { util::WriteFileAtomically(file, j.dump(2) + "\n"); }

json VariantJson(const Variant& v) {
  return {{"name", v.Name()},
          {"input_mode", data::ToString(v.view)},
          {"rotation", v.rotation},
          {"head", model::ToString(v.head)},
          {"sequence_length", v.sequence_length}};
}

eval::ErrorSummary SummaryFromJson(const json& j) {
  eval::ErrorSummary s;
  s.frames = j.at("frames").get<int64_t>();
  s.median_position_m = j.at("median_position_m").get<double>();
  s.median_orientation_deg = j.at("median_orientation_deg").get<double>();
  s.mean_position_m = j.at("mean_position_m").get<double>();
  s.mean_orientation_deg = j.at("mean_orientation_deg").get<double>();
  s.within_025m_2deg = j.at("within_025m_2deg").get<double>();
  s.within_05m_5deg = j.at("within_05m_5deg").get<double>();
  s.within_5m_10deg = j.at("within_5m_10deg").get<double>();
  return s;
}

json RecordJson(const RunRecord& r) {
  json j = RunOutcomeJson(r);
  j["name"] = r.name;
  j["variant"] = VariantJson(r.variant);
  return j;
}

// The parts of a run folder's experiment.json that its config does not say.
void ReadRecord(const fs::path& file, RunRecord* r) {
  const json j = ReadJson(file);
  try {
    r->outcome = j.at("outcome").get<std::string>();
    r->epochs = j.at("epochs").get<int64_t>();
    r->global_step = j.at("global_step").get<int64_t>();
    r->train_seconds = j.at("train_seconds").get<double>();
    r->wall_seconds = j.at("wall_seconds").get<double>();
    r->images_per_second = j.at("images_per_second").get<double>();
    if (r->outcome == "finished") r->test = SummaryFromJson(j.at("test"));
  } catch (const json::exception& e) {
    throw std::runtime_error(file.string() + ": " + e.what());
  }
}

// A run folder from another budget or grid must not be mistaken for this one.
void CheckSameConfig(const fs::path& config_file, const train::TrainConfig& planned) {
  json stored = ReadJson(config_file);
  json wanted = train::ToJson(planned);
  for (const std::string& key : kEnvironmentKeys) {
    stored.erase(key);
    wanted.erase(key);
  }
  for (const auto& [key, value] : wanted.items()) {
    if (!stored.contains(key) || stored[key] != value) {
      throw std::invalid_argument(config_file.string() + ": key '" + key + "' is " +
                                  (stored.contains(key) ? stored[key].dump() : std::string("missing")) +
                                  " where this grid and budget need " + value.dump() +
                                  ": the folder holds another experiment (use another --out)");
    }
  }
}

struct PlannedRun {
  Variant variant;
  uint64_t seed = 0;
  std::string Name() const { return RunName(variant, seed); }
};

class Runner {
 public:
  explicit Runner(const ExperimentOptions& options)
      : options_(options), grid_(MakeGrid(options.grid)), budget_(MakeBudget(options.budget)) {
    if (options_.seeds.empty()) throw std::invalid_argument("--seeds: give at least one seed");
    if (std::set<uint64_t>(options_.seeds.begin(), options_.seeds.end()).size() != options_.seeds.size()) {
      throw std::invalid_argument("--seeds: a seed is given twice");
    }
    env_.data = options_.data.string();
    env_.threads = options_.threads;
    env_.workers = options_.workers;
    env_.pretrained = options_.pretrained;
  }

  ExperimentResult Run();

 private:
  std::vector<PlannedRun> FixedRuns() const;
  std::vector<PlannedRun> LaterRuns(const std::map<std::string, int>& best_lengths) const;
  std::map<std::string, int> ResolveBestLengths() const;
  std::map<std::string, int> ProvisionalBestLengths() const;
  void ResolveRows(const std::map<std::string, int>& best_lengths);
  double Cost(const Variant& v) const;
  const RunRecord& Execute(const PlannedRun& run, size_t index, size_t total);
  const RunRecord* Find(const std::string& name) const;
  void ExportFinal();
  void Log(const std::string& line) const {
    if (util::Progress::Enabled()) std::fprintf(stderr, "experiments: %s\n", line.c_str());
  }

  ExperimentOptions options_;
  Grid grid_;
  Budget budget_;
  RunEnvironment env_;
  data::Dataset train_set_;
  int64_t test_frames_ = 0;
  ExperimentResult result_;
  Clock::time_point start_;
  // For the ETA: the cost (frame passes) and seconds of the runs trained in this invocation.
  double cost_done_ = 0;
  double seconds_done_ = 0;
  double cost_left_ = 0;
};

const RunRecord* Runner::Find(const std::string& name) const {
  for (const RunRecord& r : result_.runs) {
    if (r.name == name) return &r;
  }
  return nullptr;
}

std::vector<PlannedRun> Runner::FixedRuns() const {
  std::vector<PlannedRun> runs;
  std::set<std::string> names;
  for (const Table& table : grid_.tables) {
    for (const Group& group : table.groups) {
      for (const Row& row : group.rows) {
        if (!row.best_length_of.empty()) continue;
        const PlannedRun run{row.variant, options_.seeds[0]};
        if (names.insert(run.Name()).second) runs.push_back(run);
      }
    }
  }
  return runs;
}

// With the best lengths known: the first seed of the rows that take one, then every other seed of
// the headline rows and of each searched table's winner.
std::vector<PlannedRun> Runner::LaterRuns(const std::map<std::string, int>& best_lengths) const {
  std::set<std::string> names;
  for (const PlannedRun& run : FixedRuns()) names.insert(run.Name());
  std::vector<PlannedRun> runs;
  auto add = [&](const PlannedRun& run) {
    if (names.insert(run.Name()).second) runs.push_back(run);
  };
  auto resolved = [&](const Row& row) {
    Variant v = row.variant;
    if (!row.best_length_of.empty()) v.sequence_length = best_lengths.at(row.best_length_of);
    return v;
  };
  for (const Table& table : grid_.tables) {
    for (const Group& group : table.groups) {
      for (const Row& row : group.rows) add({resolved(row), options_.seeds[0]});
    }
  }
  for (size_t s = 1; s < options_.seeds.size(); ++s) {
    for (const Table& table : grid_.tables) {
      for (const Group& group : table.groups) {
        for (const Row& row : group.rows) {
          const Variant v = resolved(row);
          const bool winner = table.search_length && v.head == model::HeadKind::kLstm && best_lengths.count(table.id) &&
                              best_lengths.at(table.id) == v.sequence_length;
          if (row.headline || winner) add({v, options_.seeds[s]});
        }
      }
    }
  }
  return runs;
}

// Before the first-seed runs are done: the first LSTM row of each searched table, so the run
// count is known from the start.
std::map<std::string, int> Runner::ProvisionalBestLengths() const {
  std::map<std::string, int> lengths;
  for (const Table& table : grid_.tables) {
    if (!table.search_length) continue;
    for (const Group& group : table.groups) {
      for (const Row& row : group.rows) {
        if (row.variant.head == model::HeadKind::kLstm && !lengths.count(table.id)) {
          lengths[table.id] = row.variant.sequence_length;
        }
      }
    }
  }
  return lengths;
}

// Score of an LSTM row: position and orientation error, each relative to its group's reference
// (first seed); the lowest sum wins.
std::map<std::string, int> Runner::ResolveBestLengths() const {
  std::map<std::string, int> lengths;
  for (const Table& table : grid_.tables) {
    if (!table.search_length) continue;
    double best_score = INFINITY;
    for (const Group& group : table.groups) {
      const RunRecord* reference = Find(RunName(group.rows[0].variant, options_.seeds[0]));
      if (reference == nullptr || reference->outcome != "finished") continue;
      for (const Row& row : group.rows) {
        if (row.variant.head != model::HeadKind::kLstm) continue;
        const RunRecord* r = Find(RunName(row.variant, options_.seeds[0]));
        if (r == nullptr || r->outcome != "finished") continue;
        const double score = r->test.median_position_m / reference->test.median_position_m +
                             r->test.median_orientation_deg / reference->test.median_orientation_deg;
        if (score < best_score) {
          best_score = score;
          lengths[table.id] = row.variant.sequence_length;
        }
      }
    }
    if (!lengths.count(table.id)) {
      throw std::runtime_error(table.id + ": no LSTM run finished, so no best sequence length to carry on with");
    }
  }
  return lengths;
}

void Runner::ResolveRows(const std::map<std::string, int>& best_lengths) {
  for (Table& table : grid_.tables) {
    for (Group& group : table.groups) {
      for (Row& row : group.rows) {
        if (!row.best_length_of.empty()) row.variant.sequence_length = best_lengths.at(row.best_length_of);
      }
    }
  }
}

// Frame passes of a run: every epoch its training samples (forward and backward) and one
// forward pass over the test split (about a third of a training pass per frame).
double Runner::Cost(const Variant& v) const {
  const int length = v.head == model::HeadKind::kLstm ? v.sequence_length : 1;
  const double frames = static_cast<double>(data::MakeSequences(train_set_, length, length).size()) * length;
  return budget_.epochs * (frames * (v.rotation ? 2 : 1) + test_frames_ / 3.0);
}

const RunRecord& Runner::Execute(const PlannedRun& run, size_t index, size_t total) {
  const std::string name = run.Name();
  const fs::path run_dir = options_.out / "runs" / name;
  const train::TrainConfig config = RunConfig(run.variant, budget_, run.seed, env_);
  RunRecord record;
  record.name = name;
  record.variant = run.variant;
  record.seed = run.seed;
  record.train_command = TrainCommand(config, run_dir.string());
  const double cost = Cost(run.variant);
  const std::string head = "run " + std::to_string(index + 1) + "/" + std::to_string(total) + " " + name;

  const fs::path marker = run_dir / "experiment.json";
  if (fs::exists(run_dir / "config.json")) CheckSameConfig(run_dir / "config.json", config);
  if (fs::exists(marker)) {
    ReadRecord(marker, &record);
    record.state = "skipped";
    record.log = train::ReadRunLog(run_dir / "log.csv");
    cost_left_ -= cost;
    Log(head + ": finished before, skipped");
    result_.runs.push_back(record);
    return result_.runs.back();
  }

  const Clock::time_point start = Clock::now();
  double done_share = 0;  // of the run's epochs, before this session
  std::string eta = seconds_done_ > 0 ? Duration(cost_left_ * seconds_done_ / cost_done_) : "after the first run";
  train::TrainResult trained;
  if (fs::exists(run_dir / "checkpoint.pt")) {
    int64_t epochs_before = 0;
    for (const train::LogRow& row : train::ReadRunLog(run_dir / "log.csv")) {
      epochs_before = std::max(epochs_before, row.epoch);
    }
    done_share = std::min(1.0, static_cast<double>(epochs_before) / budget_.epochs);
    Log(head + ": resuming after epoch " + std::to_string(epochs_before) + " (elapsed " +
        Duration(SecondsSince(start_)) + ", grid ETA " + eta + ")");
    record.state = "resumed";
    trained = train::Resume(run_dir, {{"threads", config.threads},
                                      {"workers", config.workers},
                                      {"data", config.data},
                                      {"epochs", config.epochs},
                                      {"max_steps", 0}});
  } else {
    Log(head + ": training " + run.variant.Description() + ", seed " + std::to_string(run.seed) + " (elapsed " +
        Duration(SecondsSince(start_)) + ", grid ETA " + eta + ")");
    record.state = "trained";
    trained = train::Train(config, run_dir);
  }
  record.epochs = trained.epochs_done;
  record.global_step = trained.global_step;
  if (trained.outcome == train::TrainResult::Outcome::kNonFiniteLoss) {
    record.outcome = "non_finite_loss";
    Log(head + ": " + trained.message);
  } else {
    record.outcome = "finished";
    train::EvalOptions eval_options;
    eval_options.run_dir = run_dir;
    eval_options.data = config.data;
    eval_options.threads = config.threads;
    record.test = train::Evaluate(eval_options).summary;
  }
  record.log = train::ReadRunLog(run_dir / "log.csv");
  double frames = 0;
  for (const train::LogRow& row : record.log) {
    if (!std::isfinite(row.seconds)) continue;
    record.train_seconds += row.seconds;
    frames += row.seconds * row.images_per_second;
  }
  record.images_per_second = record.train_seconds > 0 ? frames / record.train_seconds : 0;
  record.wall_seconds = SecondsSince(start);
  WriteJsonAtomically(marker, RecordJson(record));

  cost_done_ += cost * (1 - done_share);
  seconds_done_ += record.wall_seconds;
  cost_left_ -= cost;
  char line[256];
  std::snprintf(line, sizeof(line), ": %s in %s, test median %.3f m, %.2f deg", record.outcome.c_str(),
                Duration(record.wall_seconds).c_str(), record.test.median_position_m,
                record.test.median_orientation_deg);
  Log(head + line);
  result_.runs.push_back(record);
  return result_.runs.back();
}

// The final model (the last row of the last table, first seed) to int8, compared with its float
// network on the whole test split.
void Runner::ExportFinal() {
  const Row& row = grid_.tables.back().groups.back().rows.back();
  const std::string name = RunName(row.variant, options_.seeds[0]);
  const RunRecord* record = Find(name);
  if (record == nullptr || record->outcome != "finished") {
    result_.int8 = {{"run", name}, {"error", "the final run did not finish"}};
    return;
  }
  const fs::path run_dir = options_.out / "runs" / name;
  const fs::path final_dir = options_.out / "final";
  const fs::path model_file = final_dir / (name + ".kestrel");
  const fs::path compare_file = final_dir / "compare.json";
  if (record->state == "skipped" && fs::exists(compare_file) && fs::exists(model_file)) {
    const json stored = ReadJson(compare_file);
    if (stored.value("run", "") == name) {
      result_.int8 = stored;
      Log("int8: " + name + " exported and compared before, skipped");
      return;
    }
  }
  fs::create_directories(final_dir);
  const Clock::time_point start = Clock::now();
  Log("int8: exporting " + name + " (calibration on " + std::to_string(budget_.calibration_frames) +
      " training frames) and comparing runtime, integer reference and float on the test split");
  exporter::ExportOptions export_options;
  export_options.calibration_frames = budget_.calibration_frames;
  export_options.golden_frames = budget_.golden_frames;
  export_options.threads = options_.threads;
  export_options.progress = util::Progress::Enabled();
  const exporter::ExportReport exported = exporter::ExportRun(run_dir, options_.data, export_options, model_file);

  exporter::CompareOptions compare_options;
  compare_options.model_file = model_file;
  compare_options.data = options_.data;
  compare_options.checkpoint = run_dir;
  compare_options.threads = options_.threads;
  compare_options.progress = util::Progress::Enabled();
  json j = exporter::ToJson(exporter::Compare(compare_options));
  j["run"] = name;
  j["model"] = model_file.string();
  j["model_bytes"] = exported.model_bytes;
  j["calibration_frames"] = exported.calibration_frames;
  j["calibration"] = exporter::ToString(export_options.calibration);
  j["golden_frames"] = exported.golden_frames;
  j["clamped_biases"] = exported.clamped_biases;
  j["seconds"] = SecondsSince(start);
  j["export_command"] = "kestrel export --checkpoint " + run_dir.string() + " --calib-data " + options_.data.string() +
                        " --out " + model_file.string() + " --calib-frames " +
                        std::to_string(budget_.calibration_frames) + " --golden " +
                        std::to_string(budget_.golden_frames);
  j["compare_command"] = "kestrel compare --model " + model_file.string() + " --data " + options_.data.string() +
                         " --checkpoint " + run_dir.string();
  WriteJsonAtomically(compare_file, j);
  result_.int8 = j;
  Log("int8: " + std::to_string(j["mismatched_values"].get<int64_t>()) + " mismatched values over " +
      std::to_string(j["frames"].get<int>()) + " frames");
}

ExperimentResult Runner::Run() {
  start_ = Clock::now();
  fs::create_directories(options_.out / "runs");

  data::LoadOptions labels_only;
  labels_only.require_images = false;
  train_set_ = data::LoadDataset(options_.data, data::Split::kTrain, data::DatasetFormat::kAuto, labels_only);
  const data::Dataset test_set = data::LoadDataset(options_.data, data::Split::kTest);
  test_frames_ = static_cast<int64_t>(test_set.frames.size());
  result_.train_frames = static_cast<int64_t>(train_set_.frames.size());
  result_.test_frames = test_frames_;
  result_.baselines = eval::ComputeBaselines(data::LoadDataset(options_.data, data::Split::kTrain), test_set);

  const std::vector<PlannedRun> fixed = FixedRuns();
  size_t total = fixed.size() + LaterRuns(ProvisionalBestLengths()).size();
  for (const PlannedRun& run : fixed) cost_left_ += Cost(run.variant);
  for (const PlannedRun& run : LaterRuns(ProvisionalBestLengths())) cost_left_ += Cost(run.variant);
  std::string seeds;
  for (uint64_t seed : options_.seeds) seeds += (seeds.empty() ? "" : ",") + std::to_string(seed);
  Log(options_.grid + " grid, " + options_.budget + " budget, seeds " + seeds + ": " + std::to_string(total) +
      " runs in " + options_.out.string());

  size_t index = 0;
  for (const PlannedRun& run : fixed) Execute(run, index++, total);
  const std::map<std::string, int> best = ResolveBestLengths();
  for (const auto& [table, length] : best) Log(table + ": the best LSTM length is " + std::to_string(length));
  result_.best_lengths = best;
  ResolveRows(best);
  const std::vector<PlannedRun> later = LaterRuns(best);
  for (const PlannedRun& run : LaterRuns(ProvisionalBestLengths())) cost_left_ -= Cost(run.variant);
  for (const PlannedRun& run : later) cost_left_ += Cost(run.variant);
  total = fixed.size() + later.size();
  for (const PlannedRun& run : later) Execute(run, index++, total);

  ExportFinal();
  result_.wall_seconds = SecondsSince(start_);
  ReportInput input{grid_, budget_, options_, result_};
  const ReportFiles files = WriteReport(input);
  result_.report_md = files.markdown;
  result_.report_json = files.json;
  Log("report: " + files.markdown.string() + ", " + files.json.string() + " (" + Duration(result_.wall_seconds) +
      " in all)");
  return result_;
}

}  // namespace

json RunOutcomeJson(const RunRecord& r) {
  json j = {{"seed", r.seed},
            {"outcome", r.outcome},
            {"epochs", r.epochs},
            {"global_step", r.global_step},
            {"train_seconds", r.train_seconds},
            {"wall_seconds", r.wall_seconds},
            {"images_per_second", r.images_per_second},
            {"train_command", r.train_command}};
  if (r.outcome == "finished") j["test"] = eval::ToJson(r.test);
  return j;
}

ExperimentResult RunExperiments(const ExperimentOptions& options) { return Runner(options).Run(); }

}  // namespace kestrel::experiments
