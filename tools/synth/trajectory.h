// Real camera trajectories as flight paths: a Cambridge Landmarks label file, placed over the
// synthetic city by a similarity transform.
//
// Placement (PlaceTrajectory): the real world's "up" is the direction perpendicular to the
// cameras' x (right) axes, which stay nearly horizontal for hand-held and drone cameras
// whatever their pitch (the smallest-eigenvalue eigenvector of sum x_i x_i^T, signed against
// the mean camera y (down) axis). It is turned onto +z, then the trajectory's principal
// horizontal axis onto east; the trajectory is scaled down (never up) to fit 90% of the area,
// its bounding box centred on the city and its lowest camera put at the flight altitude:
//   c' = scale * rotation * (c - centroid) + offset,   R_wc' = rotation * R_wc.
#ifndef KESTREL_TOOLS_SYNTH_TRAJECTORY_H_
#define KESTREL_TOOLS_SYNTH_TRAJECTORY_H_

#include <filesystem>
#include <string>
#include <vector>

#include "tools/synth/flight.h"
#include "trainer/geometry/pose.h"

namespace kestrel::synth {

struct LabelledPose {
  int sequence = 0;  // N of seqN
  int frame = 0;     // N of frameN
  geometry::CameraPose pose;
};

// Reads `seqN/frameNNNNN.png X Y Z W P Q R` lines after the 3 header lines, ordered by sequence
// and frame number (the files are not sorted). Throws with file:line on a malformed line.
std::vector<LabelledPose> ReadCambridgeLabels(const std::filesystem::path& path);

struct TrajectoryPlacement {
  Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  double scale = 1.0;
  Eigen::Vector3d offset = Eigen::Vector3d::Zero();

  geometry::CameraPose Apply(const geometry::CameraPose& pose) const;
};

TrajectoryPlacement PlaceTrajectory(const std::vector<LabelledPose>& poses, double area_size, double altitude);

// One flight sequence per real sequence, frames at i / frame_rate.
std::vector<FlightSequence> FlyTrajectory(const std::vector<LabelledPose>& poses, const TrajectoryPlacement& placement,
                                          double frame_rate);

}  // namespace kestrel::synth

#endif  // KESTREL_TOOLS_SYNTH_TRAJECTORY_H_
