#include "trainer/experiments/report.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <fstream>
#include <map>
#include <numeric>
#include <set>
#include <sstream>
#include <stdexcept>
#include <thread>

#include "trainer/eval/plots.h"
#include "trainer/util/atomic_file.h"

namespace kestrel::experiments {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

std::string Format(const char* format, double value) {
  char text[64];
  std::snprintf(text, sizeof(text), format, value);
  return text;
}

// Mean, range and sample standard deviation of one quantity over the seeds of a row.
struct SeedStat {
  std::vector<uint64_t> seeds;
  std::vector<double> values;
  double mean = NAN, min = NAN, max = NAN, std_dev = NAN;

  void Add(uint64_t seed, double value) {
    seeds.push_back(seed);
    values.push_back(value);
    const double n = static_cast<double>(values.size());
    mean = std::accumulate(values.begin(), values.end(), 0.0) / n;
    min = *std::min_element(values.begin(), values.end());
    max = *std::max_element(values.begin(), values.end());
    double sum = 0;
    for (double v : values) sum += (v - mean) * (v - mean);
    std_dev = values.size() > 1 ? std::sqrt(sum / (n - 1)) : NAN;
  }

  // "0.312" for one seed, "0.312 (0.301..0.323)" for several.
  std::string Cell(const char* format) const {
    if (values.empty()) return "-";
    std::string cell = Format(format, mean);
    if (values.size() > 1) cell += " (" + Format(format, min) + ".." + Format(format, max) + ")";
    return cell;
  }

  json Json() const {
    return {{"seeds", seeds}, {"values", values}, {"mean", mean}, {"min", min}, {"max", max}, {"std", std_dev}};
  }
};

// (reference - value) / reference in %: positive is better than the reference.
double Improvement(double reference, double value) { return 100.0 * (reference - value) / reference; }

std::string PercentCell(double percent) {
  if (!std::isfinite(percent)) return "-";
  return Format("%+.1f%%", percent);
}

class ReportWriter {
 public:
  explicit ReportWriter(const ReportInput& in) : in_(in), out_(in.options.out) {
    for (const RunRecord& r : in_.result.runs) records_[r.name] = &r;
    fs::path data = in_.options.data.lexically_normal();
    if (data.filename().empty()) data = data.parent_path();
    dataset_ = data.filename().string();
  }

  ReportFiles Write();

 private:
  struct RowStats {
    SeedStat position, orientation;
    int diverged = 0;
  };
  RowStats Stats(const Variant& v) const;
  const RunRecord* Find(const Variant& v, uint64_t seed) const {
    auto it = records_.find(RunName(v, seed));
    return it == records_.end() ? nullptr : it->second;
  }

  void Header(std::ostream& md);
  void Baselines(std::ostream& md);
  void Tables(std::ostream& md);
  void Findings(std::ostream& md);
  void Curves(std::ostream& md);
  void Int8(std::ostream& md);
  void Repeatability(std::ostream& md);
  void Timings(std::ostream& md);
  void Commands(std::ostream& md);
  std::vector<Variant> HeadlineVariants() const;
  bool IsHeadline(const Table& table, const Row& row) const;

  const ReportInput& in_;
  fs::path out_;
  std::string dataset_;
  std::map<std::string, const RunRecord*> records_;
  json json_;
  std::vector<fs::path> figures_;
};

ReportWriter::RowStats ReportWriter::Stats(const Variant& v) const {
  RowStats s;
  for (uint64_t seed : in_.options.seeds) {
    const RunRecord* r = Find(v, seed);
    if (r == nullptr) continue;
    if (r->outcome != "finished") {
      ++s.diverged;
      continue;
    }
    s.position.Add(seed, r->test.median_position_m);
    s.orientation.Add(seed, r->test.median_orientation_deg);
  }
  return s;
}

bool ReportWriter::IsHeadline(const Table& table, const Row& row) const {
  if (row.headline) return true;
  auto best = in_.result.best_lengths.find(table.id);
  return table.search_length && row.variant.head == model::HeadKind::kLstm && best != in_.result.best_lengths.end() &&
         best->second == row.variant.sequence_length;
}

std::vector<Variant> ReportWriter::HeadlineVariants() const {
  std::vector<Variant> variants;
  std::set<std::string> names;
  for (const Table& table : in_.grid.tables) {
    for (const Group& group : table.groups) {
      for (const Row& row : group.rows) {
        if (IsHeadline(table, row) && names.insert(row.variant.Name()).second) variants.push_back(row.variant);
      }
    }
  }
  return variants;
}

void ReportWriter::Header(std::ostream& md) {
  const std::time_t now = std::time(nullptr);
  char date[32];
  std::strftime(date, sizeof(date), "%Y-%m-%d %H:%M UTC", std::gmtime(&now));
  std::string seeds;
  for (uint64_t s : in_.options.seeds) seeds += (seeds.empty() ? "" : ", ") + std::to_string(s);
  md << "# Experiments on " << dataset_ << "\n\n";
  md << "The " << in_.options.grid << " grid (" << in_.result.runs.size() << " training runs, seeds " << seeds
     << ") under the `" << in_.budget.name << "` budget, written by `kestrel experiments` on " << date
     << ". Every number below was measured by this invocation or by the earlier ones whose finished runs it "
        "reused (report.json holds them all).\n\n";
  md << "    " << in_.options.command_line << "\n\n";
  md << "Data: `" << in_.options.data.string() << "`, " << in_.result.train_frames << " training frames, "
     << in_.result.test_frames << " test frames.\n\n";

  md << "## Budget\n\n";
  md << "| input | GoogLeNet width | epochs | frames per step | Adam learning rate | rotation | loss |\n";
  md << "|---|---|---|---|---|---|---|\n";
  md << "| " << in_.budget.input_size << " x " << in_.budget.input_size << " | " << in_.budget.width_multiplier << " | "
     << in_.budget.epochs << " | " << in_.budget.frames_per_batch << " | " << in_.budget.learning_rate << " | +-"
     << in_.budget.rotation_deg << " deg | learnable (sx 0, sq -3), L1 |\n\n";
  md << in_.budget.rationale << "\n\n";
  md << "Crop rows train on **centred** crops (the paper's Table 1 baseline; `--crop-train centre`). "
     << (in_.budget.preset.empty()
             ? std::string("The learning rate is constant and the last epoch's checkpoint is evaluated.")
             : "The `" + in_.budget.preset +
                   "` preset's schedule applies, and each run is evaluated with its best.pt (chosen by the run's "
                   "`val_selection` rule on the validation split carved from the training recordings; the test "
                   "split chooses nothing).")
     << "\n\n";
  md << "**Sequence lengths are compared at equal cost.** Every run sees each training frame once per epoch: an "
        "LSTM run of length L trains on windows of L consecutive frames that start every L frames (sequence "
        "stride L), and every optimiser step takes "
     << in_.budget.frames_per_batch << " frames (" << in_.budget.frames_per_batch
     << " / L windows). So FC and every L get the same frames per epoch, the same steps per epoch and the same "
        "epochs; only the grouping into windows differs (the frames after the last whole window of a recording are "
        "left out, at most L - 1 per recording). Evaluation predicts every test frame: frame t takes the last step "
        "of the window that ends at t. With rotation augmentation an epoch holds every sample twice (as is and "
        "rotated), as in the paper.\n\n";
  if (!in_.options.pretrained.empty()) {
    md << "Every run starts from the ImageNet backbone `" << in_.options.pretrained << "`.\n\n";
  } else {
    md << "Every run starts from random weights (seeded): no ImageNet backbone was given (`--pretrained`).\n\n";
  }
}

void ReportWriter::Baselines(std::ostream& md) {
  md << "## Baselines that need no learning\n\n";
  md << "| baseline | median position (m) | median orientation (deg) | mean position (m) | mean orientation (deg) "
        "|\n|---|---|---|---|---|\n";
  auto row = [&](const char* name, const eval::ErrorSummary& s) {
    md << "| " << name << " | " << Format("%.3f", s.median_position_m) << " | "
       << Format("%.2f", s.median_orientation_deg) << " | " << Format("%.3f", s.mean_position_m) << " | "
       << Format("%.2f", s.mean_orientation_deg) << " |\n";
  };
  const eval::Baselines& baselines = in_.result.baselines;
  row("mean training pose", baselines.mean_pose);
  row("nearest training thumbnail (16 x 12 gray, zero mean, L2)", baselines.nearest_thumbnail);
  row("bound: nearest training pose, chosen with the true pose", baselines.nearest_pose_bound);
  md << "\nThe bound is no method: for each test frame the smallest position error, and on its own the smallest "
        "orientation error, of any training pose. An answer taken from the training poses (a retrieval, or a "
        "network that places a new view near the training views) cannot be better; below it, a network "
        "places frames between or beyond the poses it was trained on.\n\n";
  json_["baselines"] = eval::ToJson(baselines);
}

void ReportWriter::Tables(std::ostream& md) {
  md << "## The paper's tables\n\n";
  md << "Test-split median errors of the final checkpoint. A cell with several seeds is their mean with the range "
        "over the seeds in brackets; the improvement is against the first row of the group (positive: lower "
        "error), from the means.\n\n";
  int number = 1;
  for (const Table& table : in_.grid.tables) {
    json jt = {{"id", table.id}, {"title", table.title}, {"paper", table.paper}};
    md << "### " << number++ << ". " << table.title << "\n\n" << table.paper << ".\n\n";
    auto best = in_.result.best_lengths.find(table.id);
    if (table.search_length && best != in_.result.best_lengths.end()) {
      md << "Best LSTM length: **L = " << best->second
         << "** (lowest sum of position and orientation error relative to the FC row, seed " << in_.options.seeds[0]
         << "; chosen on the test split, as the paper's tables are; it is then trained with every seed).\n\n";
      jt["best_sequence_length"] = best->second;
    }
    md << "| configuration | seeds | median position (m) | median orientation (deg) | position improvement | "
          "orientation improvement |\n|---|---|---|---|---|---|\n";
    for (const Group& group : table.groups) {
      json jg = {{"label", group.label}};
      const RowStats reference = Stats(group.rows[0].variant);
      for (size_t i = 0; i < group.rows.size(); ++i) {
        const Row& row = group.rows[i];
        const RowStats s = Stats(row.variant);
        std::string label = row.variant.Description();
        if (!group.label.empty() && i == 0) label = "**" + group.label + "**: " + label;
        std::string seeds;
        for (uint64_t seed : s.position.seeds) seeds += (seeds.empty() ? "" : ", ") + std::to_string(seed);
        if (s.diverged > 0) seeds += (seeds.empty() ? "" : ", ") + std::to_string(s.diverged) + " diverged";
        const double dp = Improvement(reference.position.mean, s.position.mean);
        const double dq = Improvement(reference.orientation.mean, s.orientation.mean);
        md << "| " << label << " | " << seeds << " | " << s.position.Cell("%.3f") << " | " << s.orientation.Cell("%.2f")
           << " | " << (i == 0 ? "reference" : PercentCell(dp)) << " | " << (i == 0 ? "reference" : PercentCell(dq))
           << " |\n";
        json jr = {{"variant", row.variant.Name()},
                   {"description", row.variant.Description()},
                   {"reference", i == 0},
                   {"median_position_m", s.position.Json()},
                   {"median_orientation_deg", s.orientation.Json()},
                   {"diverged_runs", s.diverged}};
        if (i > 0) {
          jr["position_improvement_percent"] = dp;
          jr["orientation_improvement_percent"] = dq;
        }
        jg["rows"].push_back(jr);
      }
      jt["groups"].push_back(jg);
    }
    md << "\n";
    json_["tables"].push_back(jt);
  }
}

// Each headline row against its group's reference, seed by seed.
void ReportWriter::Findings(std::ostream& md) {
  md << "## Which of the paper's findings hold here\n\n";
  md << "Each headline row against the first row of its group, seed by seed (the same seed for both; the mean "
        "of the per-seed improvements and their range). \"better on every seed\" needs a lower error on each "
        "seed; \"better on average\" a positive mean only.\n\n";
  md << "| table | change | against | position improvement | orientation improvement | position | orientation "
        "|\n|---|---|---|---|---|---|---|\n";
  auto verdict = [](const SeedStat& s) -> std::string {
    if (s.values.empty()) return "not measured";
    if (s.min > 0) return s.values.size() > 1 ? "better on every seed" : "better (one seed)";
    if (s.mean > 0) return "better on average only";
    return "not better";
  };
  int number = 1;
  for (const Table& table : in_.grid.tables) {
    for (const Group& group : table.groups) {
      const Variant& reference = group.rows[0].variant;
      for (size_t i = 1; i < group.rows.size(); ++i) {
        const Row& row = group.rows[i];
        if (!IsHeadline(table, row)) continue;
        SeedStat dp, dq;
        for (uint64_t seed : in_.options.seeds) {
          const RunRecord* a = Find(reference, seed);
          const RunRecord* b = Find(row.variant, seed);
          if (a == nullptr || b == nullptr || a->outcome != "finished" || b->outcome != "finished") continue;
          dp.Add(seed, Improvement(a->test.median_position_m, b->test.median_position_m));
          dq.Add(seed, Improvement(a->test.median_orientation_deg, b->test.median_orientation_deg));
        }
        auto cell = [](const SeedStat& s) {
          if (s.values.empty()) return std::string("-");
          std::string text = PercentCell(s.mean);
          if (s.values.size() > 1) text += " (" + PercentCell(s.min) + ".." + PercentCell(s.max) + ")";
          return text;
        };
        md << "| " << number << " | " << row.variant.Description() << " | " << reference.Description() << " | "
           << cell(dp) << " | " << cell(dq) << " | " << verdict(dp) << " | " << verdict(dq) << " |\n";
        json_["findings"].push_back({{"table", table.id},
                                     {"variant", row.variant.Name()},
                                     {"reference", reference.Name()},
                                     {"position_improvement_percent", dp.Json()},
                                     {"orientation_improvement_percent", dq.Json()},
                                     {"position", verdict(dp)},
                                     {"orientation", verdict(dq)}});
      }
    }
    ++number;
  }
  md << "\n";
}

// The paper's figure 2: train and test median errors per epoch, one figure per headline variant
// (first seed); trajectories of the first and the last row of the last table.
void ReportWriter::Curves(std::ostream& md) {
  const fs::path dir = out_ / "figures";
  fs::create_directories(dir);
  const uint64_t seed = in_.options.seeds[0];
  md << "## Training curves\n\n";
  md << "Median position and orientation error per epoch, on the training predictions of the epoch (train mode, "
        "augmented) and on the test split (epoch 0: the untrained network), as in the paper's figure 2; seed "
     << seed << ".\n\n";
  for (const Variant& v : HeadlineVariants()) {
    const RunRecord* r = Find(v, seed);
    if (r == nullptr || r->log.empty()) continue;
    const fs::path png = dir / (r->name + "-curves.png");
    eval::PlotErrorCurves(train::ErrorCurves(r->log), png,
                          dataset_ + ": " + v.Description() + ", seed " + std::to_string(seed));
    figures_.push_back(png);
    md << "![" << v.Description() << "](figures/" << png.filename().string() << ")\n\n";
  }
  md << "## Trajectories\n\n";
  md << "Camera centres from above: training truth, test truth, test predictions (seed " << seed << ").\n\n";
  const Group& last = in_.grid.tables.back().groups.back();
  for (const Variant& v : {last.rows.front().variant, last.rows.back().variant}) {
    const RunRecord* r = Find(v, seed);
    const fs::path source = out_ / "runs" / RunName(v, seed) / "trajectory_test.png";
    if (r == nullptr || !fs::exists(source)) continue;
    const fs::path png = dir / (r->name + "-trajectory.png");
    fs::copy_file(source, png, fs::copy_options::overwrite_existing);
    figures_.push_back(png);
    md << "![" << v.Description() << "](figures/" << png.filename().string() << ")\n\n";
  }
}

void ReportWriter::Int8(std::ostream& md) {
  const json& j = in_.result.int8;
  json_["int8"] = j;
  md << "## The int8 runtime beside the float network (final model)\n\n";
  if (j.is_null() || j.contains("error")) {
    md << "Not measured: " << (j.is_null() ? std::string("no final run") : j["error"].get<std::string>()) << ".\n\n";
    return;
  }
  const int64_t mismatched = j["mismatched_values"].get<int64_t>();
  md << "`" << j["run"].get<std::string>() << "` exported to int8 (" << j["model_bytes"].get<size_t>() << " bytes, "
     << j["calibration"].get<std::string>() << " calibration on " << j["calibration_frames"].get<int>()
     << " training frames), then the runtime, the integer reference and the float network on the "
     << j["frames"].get<int>() << " test frames (`kestrel compare`).\n\n";
  md << "| on the test split | median position (m) | median orientation (deg) | mean position (m) | mean "
        "orientation (deg) |\n|---|---|---|---|---|\n";
  for (const char* which : {"float", "int"}) {
    const json& e = j[std::string(which) + "_errors"];
    md << "| " << (std::string(which) == "float" ? "float (libtorch)" : "int8 runtime") << " | "
       << Format("%.3f", e["median_position_m"].get<double>()) << " | "
       << Format("%.2f", e["median_orientation_deg"].get<double>()) << " | "
       << Format("%.3f", e["mean_position_m"].get<double>()) << " | "
       << Format("%.2f", e["mean_orientation_deg"].get<double>()) << " |\n";
  }
  md << "| int8 / float | " << Format("%.3f x", j["int_over_float_position"].get<double>()) << " | "
     << Format("%.3f x", j["int_over_float_orientation"].get<double>()) << " | | |\n\n";
  md << "Bit accuracy, runtime vs integer reference: " << j["layers"].size() << " layers, "
     << j["compared_values"].get<int64_t>() << " values, **" << mismatched << " mismatched** (max "
     << j["max_abs_diff_lsb"].get<int64_t>() << " LSB)" << (mismatched == 0 ? "" : ": THE RUNTIME IS WRONG")
     << ". Runtime pose vs float pose: position median "
     << Format("%.4f", j["float_vs_int_position_m_median"].get<double>()) << " m (max "
     << Format("%.4f", j["float_vs_int_position_m_max"].get<double>()) << "), orientation median "
     << Format("%.3f", j["float_vs_int_orientation_deg_median"].get<double>()) << " deg (max "
     << Format("%.3f", j["float_vs_int_orientation_deg_max"].get<double>()) << ").\n\n";
}

void ReportWriter::Repeatability(std::ostream& md) {
  md << "## Repeatability\n\n";
  md << "The headline rows with every seed: the test median errors per seed, their mean, sample standard "
        "deviation and range (max - min).\n\n";
  md << "| configuration | quantity |";
  for (uint64_t seed : in_.options.seeds) md << " seed " << seed << " |";
  md << " mean | std | range |\n|---|---|";
  for (size_t i = 0; i < in_.options.seeds.size(); ++i) md << "---|";
  md << "---|---|---|\n";
  for (const Variant& v : HeadlineVariants()) {
    const RowStats s = Stats(v);
    auto line = [&](const char* quantity, const SeedStat& stat, const char* format) {
      md << "| " << v.Description() << " | " << quantity << " |";
      for (uint64_t seed : in_.options.seeds) {
        auto it = std::find(stat.seeds.begin(), stat.seeds.end(), seed);
        md << " " << (it == stat.seeds.end() ? "-" : Format(format, stat.values[it - stat.seeds.begin()])) << " |";
      }
      md << " " << Format(format, stat.mean) << " | "
         << (std::isfinite(stat.std_dev) ? Format(format, stat.std_dev) : "-") << " | "
         << Format(format, stat.max - stat.min) << " |\n";
    };
    if (s.position.values.empty()) continue;
    line("position (m)", s.position, "%.3f");
    line("orientation (deg)", s.orientation, "%.2f");
    json_["repeatability"].push_back({{"variant", v.Name()},
                                      {"median_position_m", s.position.Json()},
                                      {"median_orientation_deg", s.orientation.Json()}});
  }
  md << "\n";
}

void ReportWriter::Timings(std::ostream& md) {
  md << "## Runs and timings\n\n";
  const unsigned cores = std::thread::hardware_concurrency();
  double load = NAN;
  if (std::ifstream loadavg("/proc/loadavg"); loadavg) loadavg >> load;
  md << "State is what this invocation did (trained, resumed, or skipped: finished by an earlier one). Train s is "
        "the optimiser steps' time summed over the epochs (log.csv); wall s is training plus evaluation in the "
        "session that finished the run. "
     << cores << " cores";
  if (std::isfinite(load)) md << ", load average " << Format("%.1f", load) << " when the report was written";
  md << " (the machine may be shared: timings vary with its load).\n\n";
  md << "| run | state | epochs | steps | train s | wall s | images/s | median position (m) | median orientation "
        "(deg) |\n|---|---|---|---|---|---|---|---|---|\n";
  double train_seconds = 0, wall_seconds = 0;
  for (const RunRecord& r : in_.result.runs) {
    train_seconds += r.train_seconds;
    wall_seconds += r.wall_seconds;
    const bool finished = r.outcome == "finished";
    md << "| " << r.name << " | " << r.state << (finished ? "" : " (" + r.outcome + ")") << " | " << r.epochs << " | "
       << r.global_step << " | " << Format("%.0f", r.train_seconds) << " | " << Format("%.0f", r.wall_seconds) << " | "
       << Format("%.1f", r.images_per_second) << " | " << (finished ? Format("%.3f", r.test.median_position_m) : "-")
       << " | " << (finished ? Format("%.2f", r.test.median_orientation_deg) : "-") << " |\n";
  }
  const double int8_seconds = in_.result.int8.is_object() ? in_.result.int8.value("seconds", 0.0) : 0.0;
  md << "\nIn all: " << Format("%.1f", train_seconds / 60) << " min of training steps, "
     << Format("%.1f", wall_seconds / 60) << " min of run wall time, " << Format("%.1f", int8_seconds / 60)
     << " min for export and compare; this invocation took " << Format("%.1f", in_.result.wall_seconds / 60)
     << " min.\n\n";
  json_["timing"] = {{"train_seconds", train_seconds},
                     {"run_wall_seconds", wall_seconds},
                     {"int8_seconds", int8_seconds},
                     {"invocation_wall_seconds", in_.result.wall_seconds},
                     {"cores", cores},
                     {"load_average", load}};
}

void ReportWriter::Commands(std::ostream& md) {
  md << "## Command lines\n\n";
  md << "This report:\n\n    " << in_.options.command_line << "\n\n";
  md << "Each run by hand (the same configuration, key by key; `kestrel eval --checkpoint RUN_DIR` then gives "
        "its test errors):\n\n";
  for (const RunRecord& r : in_.result.runs) md << "    " << r.train_command << "\n";
  md << "\n";
  if (in_.result.int8.contains("export_command")) {
    md << "The final model:\n\n    " << in_.result.int8["export_command"].get<std::string>() << "\n    "
       << in_.result.int8["compare_command"].get<std::string>() << "\n\n";
  }
}

ReportFiles ReportWriter::Write() {
  std::ostringstream md;
  json_["grid"] = in_.options.grid;
  json_["budget"] = ToJson(in_.budget);
  json_["data"] = in_.options.data.string();
  json_["command"] = in_.options.command_line;
  json_["seeds"] = in_.options.seeds;
  json_["pretrained"] = in_.options.pretrained;
  json_["train_frames"] = in_.result.train_frames;
  json_["test_frames"] = in_.result.test_frames;
  json_["best_sequence_lengths"] = in_.result.best_lengths;
  Header(md);
  Baselines(md);
  Tables(md);
  Findings(md);
  Int8(md);
  Repeatability(md);
  Curves(md);
  Timings(md);
  Commands(md);
  for (const RunRecord& r : in_.result.runs) {
    json jr = RunOutcomeJson(r);
    jr["name"] = r.name;
    jr["variant"] = r.variant.Name();
    jr["description"] = r.variant.Description();
    jr["state"] = r.state;
    for (const train::LogRow& row : r.log) {
      jr["curve"].push_back({{"epoch", row.epoch},
                             {"train_median_position_m", row.train_position_m},
                             {"train_median_orientation_deg", row.train_orientation_deg},
                             {"test_median_position_m", row.test_position_m},
                             {"test_median_orientation_deg", row.test_orientation_deg},
                             {"seconds", row.seconds}});
    }
    json_["runs"].push_back(jr);
  }

  ReportFiles files{out_ / "report.md", out_ / "report.json", figures_};
  for (const auto& [file, text] : {std::pair{files.markdown, md.str()}, std::pair{files.json, json_.dump(2) + "\n"}}) {
    util::WriteFileAtomically(file, text);
  }
  return files;
}

}  // namespace

ReportFiles WriteReport(const ReportInput& input) { return ReportWriter(input).Write(); }

}  // namespace kestrel::experiments
