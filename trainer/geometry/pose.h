// Camera poses and the conventions of docs/architecture.md, in one place. All rotation maths uses Eigen.
//
// Camera frame: x right, y down, z forward (OpenCV). A pose is the camera centre c in world
// coordinates (metres) and the unit quaternion q of the camera-to-world rotation R_wc, sign
// chosen so that w >= 0. A world point X is seen at X_c = R_wc^T (X - c).
#ifndef KESTREL_TRAINER_GEOMETRY_POSE_H_
#define KESTREL_TRAINER_GEOMETRY_POSE_H_

#include <Eigen/Geometry>

namespace kestrel::geometry {

struct CameraPose {
  Eigen::Vector3d position = Eigen::Vector3d::Zero();               // c
  Eigen::Quaterniond orientation = Eigen::Quaterniond::Identity();  // q_wc, w >= 0
};

// The representative of +-q with w >= 0 (for w == 0, the first non-zero of x, y, z positive),
// normalised.
Eigen::Quaterniond CanonicalQuaternion(const Eigen::Quaterniond& q);

// From a 4x4 camera-to-world matrix (7-Scenes pose files). The rotation block is projected onto
// the nearest rotation (SVD) first: real files carry 7-digit numbers that are not orthonormal.
CameraPose PoseFromCameraToWorld(const Eigen::Matrix4d& camera_to_world);
Eigen::Matrix4d CameraToWorld(const CameraPose& pose);

// Cambridge Landmarks lines hold the centre and the world-to-camera quaternion (W P Q R):
// q_wc = conj(q_cw).
CameraPose PoseFromCambridge(const Eigen::Vector3d& centre, const Eigen::Quaterniond& world_to_camera);
Eigen::Quaterniond CambridgeQuaternion(const CameraPose& pose);  // q_cw with w >= 0

// COLMAP images hold the world-to-camera transform X_c = R_cw X + t: c = -R_cw^T t,
// q_wc = conj(q_cw).
CameraPose PoseFromWorldToCamera(const Eigen::Quaterniond& world_to_camera, const Eigen::Vector3d& translation);

// The pose in another world frame, X' = scale R X + t (a similarity: metres and a chosen frame):
// c' = scale R c + t, R_wc' = R R_wc. The camera's own axes are unchanged.
CameraPose TransformWorld(const CameraPose& pose, double scale, const Eigen::Quaterniond& rotation,
                          const Eigen::Vector3d& translation);

// |c1 - c2| in metres.
double PositionError(const CameraPose& a, const CameraPose& b);
// 2 acos(clamp(|<q1, q2>|, 0, 1)) in degrees, both normalised first.
double OrientationErrorDeg(const Eigen::Quaterniond& a, const Eigen::Quaterniond& b);

// The label of an image rotated counter-clockwise on screen by `theta_rad` about the principal
// point (the positive angle of OpenCV's getRotationMatrix2D, square pixels): a roll about the
// camera's z axis, R_wc' = R_wc Rz(theta). Derivation: the rotated image shows normalised
// coordinates (x', y') = (cos t x + sin t y, -sin t x + cos t y), i.e. X_c' = Rz(-t) X_c =
// Rz(t)^T R_wc^T (X - c), so R_wc' = R_wc Rz(t).
CameraPose RollCamera(const CameraPose& pose, double theta_rad);

// A turn of the camera about its own axes: R = Ry(pan) Rx(tilt) Rz(roll). Positive pan turns
// the view to the right (the new forward axis R e_z has x > 0), positive tilt turns it up
// (y < 0: y points down), positive roll is RollCamera's (the image turns counter-clockwise).
Eigen::Matrix3d CameraRotation(double pan_rad, double tilt_rad, double roll_rad);

// The camera moved in its own frame: turned by `rotation` and shifted by `translation` (metres,
// camera axes): c' = c + R_wc t, R_wc' = R_wc R. A world point X_c seen by the old camera is
// seen by the new one at R^T (X_c - t). RollCamera(p, t) is MoveCamera(p, Rz(t), 0).
CameraPose MoveCamera(const CameraPose& pose, const Eigen::Matrix3d& rotation,
                      const Eigen::Vector3d& translation = Eigen::Vector3d::Zero());

}  // namespace kestrel::geometry

#endif  // KESTREL_TRAINER_GEOMETRY_POSE_H_
