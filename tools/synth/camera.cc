#include "tools/synth/camera.h"

#include <cmath>
#include <stdexcept>

namespace kestrel::synth {

PinholeCamera PinholeCamera::Centred(int width, int height, double focal) {
  if (width < 2 || height < 2) {
    throw std::invalid_argument("camera size " + std::to_string(width) + "x" + std::to_string(height) +
                                ": both sides must be at least 2 pixels");
  }
  PinholeCamera camera;
  camera.width = width;
  camera.height = height;
  camera.fx = camera.fy = focal > 0.0 ? focal : 585.0 * width / 640.0;
  camera.cx = 0.5 * width;
  camera.cy = 0.5 * height;
  return camera;
}

Eigen::Vector3d PinholeCamera::DirectionThrough(double u, double v) const {
  return {(u - cx) / fx, (v - cy) / fy, 1.0};
}

bool PinholeCamera::Project(const geometry::CameraPose& pose, const Eigen::Vector3d& world,
                            Eigen::Vector2d* pixel) const {
  const Eigen::Vector3d xc = pose.orientation.normalized().toRotationMatrix().transpose() * (world - pose.position);
  if (xc.z() <= 0.0) return false;
  *pixel = Eigen::Vector2d(fx * xc.x() / xc.z() + cx, fy * xc.y() / xc.z() + cy);
  return true;
}

double PinholeCamera::HorizontalFovDeg() const { return 2.0 * std::atan(0.5 * width / fx) * 180.0 / M_PI; }
double PinholeCamera::VerticalFovDeg() const { return 2.0 * std::atan(0.5 * height / fy) * 180.0 / M_PI; }

}  // namespace kestrel::synth
