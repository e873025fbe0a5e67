// The pinhole camera the synthetic frames are rendered with, and the projection that goes with
// it. Pixel centres sit at integer coordinates (OpenCV's convention, the one getRotationMatrix2D
// and warpAffine use): pixel (u, v) covers [u - 1/2, u + 1/2] x [v - 1/2, v + 1/2].
// Camera frame x right, y down, z forward; a camera-frame point X_c is seen at
// (fx X_c.x / X_c.z + cx, fy X_c.y / X_c.z + cy).
#ifndef KESTREL_TOOLS_SYNTH_CAMERA_H_
#define KESTREL_TOOLS_SYNTH_CAMERA_H_

#include <Eigen/Core>
#include <string>

#include "trainer/geometry/pose.h"

namespace kestrel::synth {

struct PinholeCamera {
  int width = 320;
  int height = 240;
  double fx = 292.5;
  double fy = 292.5;
  double cx = 160.0;
  double cy = 120.0;

  // Square pixels of focal length `focal` (pixels) and the principal point at (width / 2,
  // height / 2), as 7-Scenes' camera (640 x 480, f = 585, (320, 240)). focal <= 0 takes 7-Scenes'
  // field of view: f = 585 width / 640 (57.4 degrees across).
  static PinholeCamera Centred(int width, int height, double focal = 0.0);

  // The camera-frame direction (not normalised, z = 1) through the image point (u, v).
  Eigen::Vector3d DirectionThrough(double u, double v) const;
  // Where the world point appears; false when it is not in front of the camera.
  bool Project(const geometry::CameraPose& pose, const Eigen::Vector3d& world, Eigen::Vector2d* pixel) const;
  double HorizontalFovDeg() const;
  double VerticalFovDeg() const;
};

}  // namespace kestrel::synth

#endif  // KESTREL_TOOLS_SYNTH_CAMERA_H_
