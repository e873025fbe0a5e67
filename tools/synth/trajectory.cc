#include "tools/synth/trajectory.h"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <sstream>
#include <stdexcept>

namespace kestrel::synth {

std::vector<LabelledPose> ReadCambridgeLabels(const std::filesystem::path& path) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error(path.string() + ": cannot open");
  std::vector<LabelledPose> poses;
  std::string line;
  int number = 0;
  while (std::getline(in, line)) {
    ++number;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (number <= 3 || line.find_first_not_of(" \t") == std::string::npos) continue;
    const auto fail = [&](const std::string& why) {
      return std::runtime_error(path.string() + ":" + std::to_string(number) + ": " + why + ": '" + line + "'");
    };
    std::istringstream fields(line);
    std::string name;
    double x, y, z, w, p, q, r;
    if (!(fields >> name >> x >> y >> z >> w >> p >> q >> r)) throw fail("expected `seqN/frameN.png X Y Z W P Q R`");
    LabelledPose labelled;
    char tail = 0;
    if (std::sscanf(name.c_str(), "seq%d/frame%d.pn%c", &labelled.sequence, &labelled.frame, &tail) != 3) {
      throw fail("image name is not seqN/frameN.png");
    }
    const Eigen::Quaterniond world_to_camera(w, p, q, r);
    if (std::abs(world_to_camera.norm() - 1.0) > 1e-3) throw fail("quaternion is not unit length");
    labelled.pose = geometry::PoseFromCambridge(Eigen::Vector3d(x, y, z), world_to_camera);
    poses.push_back(labelled);
  }
  if (poses.empty()) throw std::runtime_error(path.string() + ": no poses after the 3 header lines");
  std::stable_sort(poses.begin(), poses.end(), [](const LabelledPose& a, const LabelledPose& b) {
    return a.sequence != b.sequence ? a.sequence < b.sequence : a.frame < b.frame;
  });
  return poses;
}

geometry::CameraPose TrajectoryPlacement::Apply(const geometry::CameraPose& pose) const {
  geometry::CameraPose placed;
  placed.position = scale * rotation * (pose.position - centroid) + offset;
  placed.orientation = geometry::CanonicalQuaternion(Eigen::Quaterniond(rotation) * pose.orientation);
  return placed;
}

TrajectoryPlacement PlaceTrajectory(const std::vector<LabelledPose>& poses, double area_size, double altitude) {
  if (poses.empty()) throw std::invalid_argument("PlaceTrajectory: no poses");
  if (!(altitude > 0.0)) throw std::invalid_argument("PlaceTrajectory: altitude " + std::to_string(altitude) + " <= 0");
  TrajectoryPlacement placement;
  Eigen::Matrix3d scatter = Eigen::Matrix3d::Zero();
  Eigen::Vector3d mean_down = Eigen::Vector3d::Zero();
  for (const LabelledPose& p : poses) {
    const Eigen::Matrix3d r = p.pose.orientation.toRotationMatrix();
    scatter += r.col(0) * r.col(0).transpose();
    mean_down += r.col(1);
    placement.centroid += p.pose.position;
  }
  placement.centroid /= static_cast<double>(poses.size());
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> solver(scatter);
  Eigen::Vector3d up = solver.eigenvectors().col(0);  // eigenvalues ascending
  if (up.dot(mean_down) > 0.0) up = -up;
  const Eigen::Matrix3d level = Eigen::Quaterniond::FromTwoVectors(up, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  // The principal horizontal axis of the levelled positions onto east.
  Eigen::Matrix2d horizontal = Eigen::Matrix2d::Zero();
  for (const LabelledPose& p : poses) {
    const Eigen::Vector2d d = (level * (p.pose.position - placement.centroid)).head<2>();
    horizontal += d * d.transpose();
  }
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> axes(horizontal);
  const Eigen::Vector2d major = axes.eigenvectors().col(1);
  placement.rotation = Eigen::AngleAxisd(-std::atan2(major.y(), major.x()), Eigen::Vector3d::UnitZ()) * level;
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(1e300), hi = Eigen::Vector3d::Constant(-1e300);
  for (const LabelledPose& p : poses) {
    const Eigen::Vector3d d = placement.rotation * (p.pose.position - placement.centroid);
    lo = lo.cwiseMin(d);
    hi = hi.cwiseMax(d);
  }
  const double extent = std::max(hi.x() - lo.x(), hi.y() - lo.y());
  placement.scale = extent > 0.9 * area_size ? 0.9 * area_size / extent : 1.0;
  const Eigen::Vector3d box_centre = 0.5 * (lo + hi);
  placement.offset = Eigen::Vector3d(-placement.scale * box_centre.x(), -placement.scale * box_centre.y(),
                                     altitude - placement.scale * lo.z());
  return placement;
}

std::vector<FlightSequence> FlyTrajectory(const std::vector<LabelledPose>& poses, const TrajectoryPlacement& placement,
                                          double frame_rate) {
  if (!(frame_rate > 0.0)) throw std::invalid_argument("FlyTrajectory: frame rate must be positive");
  std::vector<FlightSequence> sequences;
  for (size_t i = 0; i < poses.size(); ++i) {
    if (i == 0 || poses[i].sequence != poses[i - 1].sequence) sequences.emplace_back();
    FlightFrame frame;
    frame.timestamp_us = std::llround(static_cast<double>(sequences.back().size()) * 1e6 / frame_rate);
    frame.pose = placement.Apply(poses[i].pose);
    sequences.back().push_back(frame);
  }
  return sequences;
}

}  // namespace kestrel::synth
