#include "trainer/train/run_log.h"

#include <cmath>
#include <cstdio>
#include <fstream>
#include <map>
#include <set>
#include <sstream>
#include <stdexcept>
#include <string>

#include "trainer/util/atomic_file.h"

namespace kestrel::train {
namespace {

namespace fs = std::filesystem;

// The one list of (column, member) for writing and reading log.csv.
template <typename Row, typename Visitor>
void VisitColumns(Row& r, Visitor&& visit) {
  visit("train_loss", r.train_loss);
  visit("train_median_position_m", r.train_position_m);
  visit("train_median_orientation_deg", r.train_orientation_deg);
  visit("val_median_position_m", r.val_position_m);
  visit("val_median_orientation_deg", r.val_orientation_deg);
  visit("val_score", r.val_score);
  visit("val_score_se", r.val_score_se);
  visit("test_median_position_m", r.test_position_m);
  visit("test_median_orientation_deg", r.test_orientation_deg);
  visit("test_mean_position_m", r.test_mean_position_m);
  visit("test_mean_orientation_deg", r.test_mean_orientation_deg);
  visit("learning_rate", r.learning_rate);
  visit("seconds", r.seconds);
  visit("images_per_second", r.images_per_second);
  visit("data_wait_share", r.data_wait_share);
  visit("sx", r.sx);
  visit("sq", r.sq);
}

std::string Header() {
  std::string header = "epoch,global_step";
  LogRow row;
  VisitColumns(row, [&](const char* name, double&) { header += std::string(",") + name; });
  return header;
}

std::string Line(LogRow row) {
  std::string line = std::to_string(row.epoch) + "," + std::to_string(row.global_step);
  VisitColumns(row, [&](const char*, double& value) {
    char cell[32] = "";
    if (std::isfinite(value)) std::snprintf(cell, sizeof(cell), "%.6g", value);
    line += std::string(",") + cell;
  });
  return line;
}

std::vector<std::string> SplitCells(const std::string& line) {
  std::vector<std::string> cells;
  std::stringstream stream(line);
  for (std::string cell; std::getline(stream, cell, ',');) cells.push_back(cell);
  if (!line.empty() && line.back() == ',') cells.emplace_back();
  return cells;
}

}  // namespace

RunLog::RunLog(fs::path path) : path_(std::move(path)) {}

void RunLog::Create() {
  rows_.clear();
  Rewrite();
}

void RunLog::Load(int64_t epochs) {
  rows_.clear();
  std::ifstream in(path_);
  if (!in) throw std::runtime_error("cannot read " + path_.string());
  std::string line;
  if (!std::getline(in, line)) throw std::runtime_error(path_.string() + ": empty (no header)");
  // Which cell holds each column: by name, so older logs with fewer columns still read.
  const std::vector<std::string> header = SplitCells(line);
  if (header.size() < 2 || header[0] != "epoch" || header[1] != "global_step") {
    throw std::runtime_error(path_.string() + ": not this trainer's log (header starts '" + line.substr(0, 40) + "')");
  }
  std::set<std::string> known;
  LogRow names;
  VisitColumns(names, [&](const char* name, double&) { known.insert(name); });
  std::map<std::string, size_t> cell_of;
  for (size_t i = 2; i < header.size(); ++i) {
    if (known.count(header[i]) == 0) throw std::runtime_error(path_.string() + ": unknown column '" + header[i] + "'");
    cell_of[header[i]] = i;
  }
  for (int line_number = 2; std::getline(in, line); ++line_number) {
    const std::vector<std::string> cells = SplitCells(line);
    LogRow row;
    std::string column = "epoch";
    try {
      if (cells.size() != header.size()) throw std::invalid_argument("cell count");
      row.epoch = std::stoll(cells[0]);
      column = "global_step";
      row.global_step = std::stoll(cells[1]);
      VisitColumns(row, [&](const char* name, double& value) {
        column = name;
        const auto it = cell_of.find(name);
        const std::string cell = it == cell_of.end() ? std::string() : cells[it->second];
        value = cell.empty() ? kNotMeasured : std::stod(cell);
      });
    } catch (const std::exception&) {
      throw std::runtime_error(path_.string() + ":" + std::to_string(line_number) + ": bad row (" +
                               std::to_string(cells.size()) + " cells for " + std::to_string(header.size()) +
                               " columns, or a bad '" + column + "' cell)");
    }
    if (row.epoch <= epochs) rows_.push_back(row);
  }
}

void RunLog::Append(const LogRow& row) {
  rows_.push_back(row);
  Rewrite();
}

// The whole file, atomically: an append that a kill cuts short would leave half a line (a log
// is one row per epoch, so rewriting it costs nothing).
void RunLog::Rewrite() {
  std::string text = Header() + "\n";
  for (const LogRow& row : rows_) text += Line(row) + "\n";
  util::WriteFileAtomically(path_, text);
}

std::vector<LogRow> ReadRunLog(const fs::path& log_csv) {
  RunLog log(log_csv);
  log.Load(std::numeric_limits<int64_t>::max());
  return log.rows();
}

std::vector<eval::EpochErrors> ErrorCurves(const std::vector<LogRow>& rows) {
  std::vector<eval::EpochErrors> epochs;
  for (const LogRow& row : rows) {
    eval::EpochErrors e;
    e.epoch = static_cast<int>(row.epoch);
    e.train_position_m = row.train_position_m;
    e.train_orientation_deg = row.train_orientation_deg;
    e.val_position_m = row.val_position_m;
    e.val_orientation_deg = row.val_orientation_deg;
    e.test_position_m = row.test_position_m;
    e.test_orientation_deg = row.test_orientation_deg;
    epochs.push_back(e);
  }
  return epochs;
}

}  // namespace kestrel::train
