#include "trainer/geometry/pose.h"

#include <Eigen/SVD>
#include <algorithm>
#include <cmath>

namespace kestrel::geometry {

Eigen::Quaterniond CanonicalQuaternion(const Eigen::Quaterniond& q) {
  Eigen::Quaterniond n = q.normalized();
  const Eigen::Vector4d c = n.coeffs();  // x, y, z, w
  bool flip = c.w() < 0;
  if (c.w() == 0) {
    for (int i = 0; i < 3; ++i) {
      if (c[i] != 0) {
        flip = c[i] < 0;
        break;
      }
    }
  }
  if (flip) n.coeffs() = -n.coeffs();
  return n;
}

CameraPose PoseFromCameraToWorld(const Eigen::Matrix4d& camera_to_world) {
  const Eigen::Matrix3d m = camera_to_world.topLeftCorner<3, 3>();
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(m, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d r = svd.matrixU() * svd.matrixV().transpose();
  if (r.determinant() < 0) {  // a reflection: flip the axis of the smallest singular value
    Eigen::Matrix3d u = svd.matrixU();
    u.col(2) = -u.col(2);
    r = u * svd.matrixV().transpose();
  }
  CameraPose pose;
  pose.position = camera_to_world.topRightCorner<3, 1>();
  pose.orientation = CanonicalQuaternion(Eigen::Quaterniond(r));
  return pose;
}

Eigen::Matrix4d CameraToWorld(const CameraPose& pose) {
  Eigen::Matrix4d t = Eigen::Matrix4d::Identity();
  t.topLeftCorner<3, 3>() = pose.orientation.normalized().toRotationMatrix();
  t.topRightCorner<3, 1>() = pose.position;
  return t;
}

CameraPose PoseFromCambridge(const Eigen::Vector3d& centre, const Eigen::Quaterniond& world_to_camera) {
  CameraPose pose;
  pose.position = centre;
  pose.orientation = CanonicalQuaternion(world_to_camera.conjugate());
  return pose;
}

Eigen::Quaterniond CambridgeQuaternion(const CameraPose& pose) {
  return CanonicalQuaternion(pose.orientation.conjugate());
}

CameraPose PoseFromWorldToCamera(const Eigen::Quaterniond& world_to_camera, const Eigen::Vector3d& translation) {
  return PoseFromCambridge(-(world_to_camera.normalized().conjugate() * translation), world_to_camera);
}

CameraPose TransformWorld(const CameraPose& pose, double scale, const Eigen::Quaterniond& rotation,
                          const Eigen::Vector3d& translation) {
  CameraPose moved;
  moved.position = scale * (rotation.normalized() * pose.position) + translation;
  moved.orientation = CanonicalQuaternion(rotation.normalized() * pose.orientation);
  return moved;
}

double PositionError(const CameraPose& a, const CameraPose& b) { return (a.position - b.position).norm(); }

double OrientationErrorDeg(const Eigen::Quaterniond& a, const Eigen::Quaterniond& b) {
  const double dot = std::abs(a.normalized().dot(b.normalized()));
  return 2.0 * std::acos(std::clamp(dot, 0.0, 1.0)) * 180.0 / M_PI;
}

CameraPose RollCamera(const CameraPose& pose, double theta_rad) {
  CameraPose rolled = pose;
  rolled.orientation = CanonicalQuaternion(pose.orientation *
                                           Eigen::Quaterniond(Eigen::AngleAxisd(theta_rad, Eigen::Vector3d::UnitZ())));
  return rolled;
}

Eigen::Matrix3d CameraRotation(double pan_rad, double tilt_rad, double roll_rad) {
  return (Eigen::AngleAxisd(pan_rad, Eigen::Vector3d::UnitY()) * Eigen::AngleAxisd(tilt_rad, Eigen::Vector3d::UnitX()) *
          Eigen::AngleAxisd(roll_rad, Eigen::Vector3d::UnitZ()))
      .toRotationMatrix();
}

CameraPose MoveCamera(const CameraPose& pose, const Eigen::Matrix3d& rotation, const Eigen::Vector3d& translation) {
  CameraPose moved;
  moved.position = pose.position + pose.orientation * translation;
  moved.orientation = CanonicalQuaternion(pose.orientation * Eigen::Quaterniond(rotation));
  return moved;
}

}  // namespace kestrel::geometry
