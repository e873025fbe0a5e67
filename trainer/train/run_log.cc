#include "trainer/train/run_log.h"

#include <cmath>
#include <cstdio>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <string>

namespace kestrel::train {
namespace {

namespace fs = std::filesystem;

// The one list of (column, member) for writing and reading log.csv.
template <typename Row, typename Visitor>
void VisitColumns(Row& r, Visitor&& visit) {
  visit("train_loss", r.train_loss);
  visit("train_median_position_m", r.train_position_m);
  visit("train_median_orientation_deg", r.train_orientation_deg);
  visit("test_median_position_m", r.test_position_m);
  visit("test_median_orientation_deg", r.test_orientation_deg);
  visit("test_mean_position_m", r.test_mean_position_m);
  visit("test_mean_orientation_deg", r.test_mean_orientation_deg);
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
  if (!std::getline(in, line) || line != Header()) {
    throw std::runtime_error(path_.string() + ": not this trainer's log (header differs)");
  }
  for (int line_number = 2; std::getline(in, line); ++line_number) {
    std::vector<std::string> cells;
    std::stringstream stream(line);
    for (std::string cell; std::getline(stream, cell, ',');) cells.push_back(cell);
    if (!line.empty() && line.back() == ',') cells.emplace_back();
    LogRow row;
    size_t i = 0;
    try {
      row.epoch = std::stoll(cells.at(i++));
      row.global_step = std::stoll(cells.at(i++));
      VisitColumns(row, [&](const char*, double& value) {
        const std::string& cell = cells.at(i++);
        value = cell.empty() ? kNotMeasured : std::stod(cell);
      });
    } catch (const std::exception&) {
      throw std::runtime_error(path_.string() + ":" + std::to_string(line_number) + ": bad cell " + std::to_string(i));
    }
    if (row.epoch <= epochs) rows_.push_back(row);
  }
}

void RunLog::Append(const LogRow& row) {
  rows_.push_back(row);
  std::ofstream out(path_, std::ios::app);
  out << Line(row) << "\n";
  if (!out) throw std::runtime_error("cannot write " + path_.string());
}

void RunLog::Rewrite() {
  std::ofstream out(path_, std::ios::trunc);
  out << Header() << "\n";
  for (const LogRow& row : rows_) out << Line(row) << "\n";
  if (!out) throw std::runtime_error("cannot write " + path_.string());
}

std::vector<LogRow> ReadRunLog(const fs::path& log_csv) {
  RunLog log(log_csv);
  log.Load(std::numeric_limits<int64_t>::max());
  return log.rows();
}

std::vector<eval::EpochErrors> ErrorCurves(const std::vector<LogRow>& rows) {
  std::vector<eval::EpochErrors> epochs;
  for (const LogRow& row : rows) {
    epochs.push_back({static_cast<int>(row.epoch), row.train_position_m, row.train_orientation_deg, row.test_position_m,
                      row.test_orientation_deg});
  }
  return epochs;
}

}  // namespace kestrel::train
