#include "trainer/import/pose_log.h"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <map>
#include <sstream>

namespace kestrel::import {
namespace fs = std::filesystem;
namespace {

constexpr double kQuaternionNormTolerance = 1e-3;

std::string Trim(const std::string& text) {
  const size_t begin = text.find_first_not_of(" \t\r");
  if (begin == std::string::npos) return "";
  return text.substr(begin, text.find_last_not_of(" \t\r") - begin + 1);
}

std::vector<std::string> Fields(const std::string& line) {
  std::vector<std::string> fields;
  std::istringstream in(line);
  for (std::string field; std::getline(in, field, ',');) fields.push_back(Trim(field));
  return fields;
}

// NED world axes (x north, y east, z down) in ENU ones (x east, y north, z up).
Eigen::Quaterniond NedToEnu() {
  Eigen::Matrix3d m;
  m << 0, 1, 0, 1, 0, 0, 0, 0, -1;
  return Eigen::Quaterniond(m);
}

Eigen::Vector3d Axis(char axis, const fs::path& file) {
  switch (axis) {
    case 'x':
      return Eigen::Vector3d::UnitX();
    case 'y':
      return Eigen::Vector3d::UnitY();
    case 'z':
      return Eigen::Vector3d::UnitZ();
  }
  throw std::invalid_argument(file.string() + ": Euler axes: '" + std::string(1, axis) + "' is not x, y or z");
}

}  // namespace

PoseLog PoseLog::Read(const fs::path& file, const PoseLogOptions& options, BadRows* bad) {
  std::ifstream in(file, std::ios::binary);
  if (!in) throw std::runtime_error(file.string() + ": cannot open the pose log");
  if (options.euler_columns && options.euler_axes.size() != 3) {
    throw std::invalid_argument("Euler axes '" + options.euler_axes + "': expected three of x, y, z (e.g. zyx)");
  }
  const double to_rad = options.angle_unit == AngleUnit::kDegrees ? M_PI / 180.0 : 1.0;
  PoseLog log;
  log.camera_to_body_ = options.camera_to_body.normalized();
  log.camera_in_body_ = options.camera_in_body;
  std::map<std::string, size_t> columns;
  std::vector<std::pair<std::string, size_t*>> wanted;
  size_t time = 0;
  std::array<size_t, 3> position{}, euler{};
  std::array<size_t, 4> quaternion{};
  wanted.emplace_back(options.time_column, &time);
  for (int i = 0; i < 3; ++i) wanted.emplace_back(options.position_columns[size_t(i)], &position[size_t(i)]);
  for (int i = 0; i < 3 && options.euler_columns; ++i)
    wanted.emplace_back((*options.euler_columns)[size_t(i)], &euler[size_t(i)]);
  for (int i = 0; i < 4 && !options.euler_columns; ++i) {
    wanted.emplace_back(options.quaternion_columns[size_t(i)], &quaternion[size_t(i)]);
  }
  const Eigen::Quaterniond world = options.world == WorldFrame::kNed ? NedToEnu() : Eigen::Quaterniond::Identity();
  int line = 0;
  std::vector<std::string> header;
  for (std::string text; std::getline(in, text);) {
    ++line;
    const std::string trimmed = Trim(text);
    if (trimmed.empty() || trimmed[0] == '#') continue;
    const std::vector<std::string> fields = Fields(trimmed);
    if (header.empty()) {
      header = fields;
      for (size_t i = 0; i < fields.size(); ++i) columns.emplace(fields[i], i);
      for (auto& [name, index] : wanted) {
        const auto found = columns.find(name);
        if (found == columns.end()) {
          throw std::runtime_error(AtLine(file, line, "no column '" + name + "' in the header ('" + trimmed + "')"));
        }
        *index = found->second;
      }
      continue;
    }
    try {
      if (fields.size() != header.size()) {
        throw RowError(data::BadItemKind::kBadLabel, AtLine(file, line,
                                                            std::to_string(fields.size()) + " fields, the header has " +
                                                                std::to_string(header.size())));
      }
      const auto value = [&](size_t column) {
        return ParseRowNumber(fields[column], file, line, "column '" + header[column] + "'");
      };
      const double t = value(time) * options.time_scale;
      const Eigen::Vector3d p(value(position[0]), value(position[1]), value(position[2]));
      Eigen::Quaterniond q;
      if (options.euler_columns) {
        q = Eigen::AngleAxisd(value(euler[0]) * to_rad, Axis(options.euler_axes[0], file)) *
            Eigen::AngleAxisd(value(euler[1]) * to_rad, Axis(options.euler_axes[1], file)) *
            Eigen::AngleAxisd(value(euler[2]) * to_rad, Axis(options.euler_axes[2], file));
      } else {
        q = Eigen::Quaterniond(value(quaternion[0]), value(quaternion[1]), value(quaternion[2]), value(quaternion[3]));
        if (std::abs(q.norm() - 1.0) > kQuaternionNormTolerance) {
          std::ostringstream what;
          what << "quaternion has norm " << q.norm() << ", expected 1";
          throw RowError(data::BadItemKind::kBadLabel, AtLine(file, line, what.str()));
        }
      }
      if (!log.times_.empty() && !(t > log.times_.back())) {
        std::ostringstream what;
        what.precision(17);
        what << "time " << t << " s is not after the previous row's " << log.times_.back() << " s";
        throw RowError(data::BadItemKind::kBadLabel, AtLine(file, line, what.str()));
      }
      log.times_.push_back(t);
      log.positions_.push_back(world * p);
      log.orientations_.push_back((world * q).normalized());
    } catch (const RowError& error) {
      bad->Add(error);
    }
  }
  if (header.empty()) throw std::runtime_error(file.string() + ": no header line naming the columns");
  if (log.times_.size() < 2) {
    throw std::runtime_error(file.string() + ": " + std::to_string(log.times_.size()) +
                             " usable rows; interpolation needs at least 2");
  }
  return log;
}

std::optional<geometry::CameraPose> PoseLog::At(double time_s) const {
  if (!(time_s >= times_.front() && time_s <= times_.back())) return std::nullopt;
  const size_t after = std::min<size_t>(size_t(std::upper_bound(times_.begin(), times_.end(), time_s) - times_.begin()),
                                        times_.size() - 1);
  const size_t before = after - 1;
  const double f = (time_s - times_[before]) / (times_[after] - times_[before]);
  const Eigen::Vector3d p = (1.0 - f) * positions_[before] + f * positions_[after];
  const Eigen::Quaterniond q = orientations_[before].slerp(f, orientations_[after]);
  geometry::CameraPose pose;
  pose.position = p + q * camera_in_body_;
  pose.orientation = geometry::CanonicalQuaternion(q * camera_to_body_);
  return pose;
}

double ParseTimeUnit(const std::string& name) {
  const std::map<std::string, double> units = {{"s", 1.0}, {"ms", 1e-3}, {"us", 1e-6}, {"ns", 1e-9}};
  const auto found = units.find(name);
  if (found == units.end()) throw std::invalid_argument("time unit '" + name + "' (s, ms, us, ns)");
  return found->second;
}

AngleUnit ParseAngleUnit(const std::string& name) {
  if (name == "deg") return AngleUnit::kDegrees;
  if (name == "rad") return AngleUnit::kRadians;
  throw std::invalid_argument("angle unit '" + name + "' (deg, rad)");
}

WorldFrame ParseWorldFrame(const std::string& name) {
  if (name == "enu") return WorldFrame::kEnu;
  if (name == "ned") return WorldFrame::kNed;
  throw std::invalid_argument("world frame '" + name + "' (enu, ned)");
}

}  // namespace kestrel::import
