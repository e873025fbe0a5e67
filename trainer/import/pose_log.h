// A pose log: a CSV of timestamped body poses (RTK GPS with attitude, motion capture, a flight
// controller log), read with configurable columns and units, turned into camera poses in
// Kestrel's conventions and sampled at any time inside the log by interpolation: position
// linear, orientation by slerp (Eigen), both between the two rows around the time. A time
// outside the log is refused, never extrapolated.
//
// The CSV: '#' lines are comments; the first other line names the columns; then one row per
// pose, fields separated by commas (spaces around them ignored). Times must increase.
#ifndef KESTREL_TRAINER_IMPORT_POSE_LOG_H_
#define KESTREL_TRAINER_IMPORT_POSE_LOG_H_

#include <array>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "trainer/geometry/pose.h"
#include "trainer/import/bad_rows.h"

namespace kestrel::import {

enum class AngleUnit { kDegrees, kRadians };
enum class WorldFrame { kEnu, kNed };  // the log's world axes; Kestrel's dataset gets ENU (x east, y north, z up)

struct PoseLogOptions {
  std::string time_column = "time";
  double time_scale = 1.0;  // log time unit in seconds (1e-3 for ms, 1e-6 for us)
  std::array<std::string, 3> position_columns = {"x", "y", "z"};
  // The body's orientation (body to world): a quaternion, scalar first ...
  std::array<std::string, 4> quaternion_columns = {"qw", "qx", "qy", "qz"};
  // ... or, when euler_columns is set, three angles applied as intrinsic rotations about
  // euler_axes in order: R = R_a0(col0) R_a1(col1) R_a2(col2). Aerospace yaw, pitch, roll is
  // columns {"yaw", "pitch", "roll"} with axes "zyx".
  std::optional<std::array<std::string, 3>> euler_columns;
  std::string euler_axes = "zyx";
  AngleUnit angle_unit = AngleUnit::kDegrees;
  WorldFrame world = WorldFrame::kEnu;
  // Where the camera sits on the body: R_bc (camera axes x right, y down, z forward, in body
  // axes) and the camera centre in body coordinates (m). Camera pose: R_wc = R_wb R_bc,
  // c = p_wb + R_wb t_bc. Identity: the log's poses are the camera's.
  Eigen::Quaterniond camera_to_body = Eigen::Quaterniond::Identity();
  Eigen::Vector3d camera_in_body = Eigen::Vector3d::Zero();
};

class PoseLog {
 public:
  // Reads the CSV; rows that do not parse, have a bad quaternion or a time that does not
  // increase go to `bad` (file:line) and are left out. Throws when the header lacks a column
  // or fewer than 2 good rows remain.
  static PoseLog Read(const std::filesystem::path& file, const PoseLogOptions& options, BadRows* bad);

  // The camera pose at `time_s` (log time, seconds); nullopt outside [first, last].
  std::optional<geometry::CameraPose> At(double time_s) const;

  double first_time() const { return times_.front(); }
  double last_time() const { return times_.back(); }
  size_t rows() const { return times_.size(); }

 private:
  std::vector<double> times_;               // seconds, increasing
  std::vector<Eigen::Vector3d> positions_;  // body, world (ENU)
  std::vector<Eigen::Quaterniond> orientations_;
  Eigen::Quaterniond camera_to_body_;
  Eigen::Vector3d camera_in_body_;
};

// "s", "ms", "us", "ns" -> seconds per unit; "deg" / "rad"; "enu" / "ned". Throw on others.
double ParseTimeUnit(const std::string& name);
AngleUnit ParseAngleUnit(const std::string& name);
WorldFrame ParseWorldFrame(const std::string& name);

}  // namespace kestrel::import

#endif  // KESTREL_TRAINER_IMPORT_POSE_LOG_H_
