// From a Kestrel pose (the camera in the model's world frame) to what a flight controller wants:
// the vehicle's body FRD frame in its local NED frame (docs/mavlink.md, "Frames").
//
//   p_ned   = R_nw p_world + t_nw                          (the world -> NED transform)
//   R_nb    = R_nw R_wc R_bc^T                             (R_wc: the pose's camera-to-world rotation;
//                                                           R_bc: camera optical -> body FRD, the mount)
//   body    = p_ned(camera) - R_nb c_b                     (c_b: the camera's position in the body frame)
//   Sigma_p = R_nw diag(position_variance) R_nw^T          (NED, m^2)
//   Sigma_o = R_bc diag(orientation_variance) R_bc^T       (body axes, rad^2; reported as roll, pitch, yaw:
//                                                           exact for small errors at level attitude)
// The lever arm's share of the position covariance (|c_b| times the angle error) is left out.
#ifndef KESTREL_MAVLINK_FRAMES_H_
#define KESTREL_MAVLINK_FRAMES_H_

#include <cstdint>

#include "kestrel/mavlink/mavlink.h"
#include "kestrel/session.h"

namespace kestrel::mavlink {

struct FrameSetup {
  // world -> local NED: p_ned = world_to_ned p_world + world_origin_ned (row-major rotation).
  double world_to_ned[3][3] = {{1, 0, 0}, {0, 1, 0}, {0, 0, 1}};
  double world_origin_ned[3] = {0, 0, 0};
  // camera optical frame (x right, y down, z forward) -> body FRD. The default: a camera looking
  // forward along the body's x axis, image right = body right, image down = body down.
  double camera_to_body[3][3] = {{0, 0, 1}, {1, 0, 0}, {0, 1, 0}};
  double camera_in_body[3] = {0, 0, 0};  // m, body FRD
};

// The vehicle's pose as the messages carry it.
struct BodyPose {
  uint64_t time_usec = 0;
  double position_ned[3] = {0, 0, 0};
  double q_ned_body[4] = {1, 0, 0, 0};  // w, x, y, z; w >= 0
  double roll = 0, pitch = 0, yaw = 0;  // ZYX Euler angles of R_nb, rad
  bool covariance_known = false;
  float pose_covariance[21] = {};  // upper triangle, row-major, of the 6x6 (x, y, z, roll, pitch, yaw)
  uint8_t reset_counter = 0;       // the session's, modulo 256
};

// The rotation of the model's quaternion (w, x, y, z), and back (w >= 0).
void QuaternionToMatrix(const double q[4], double m[3][3]);
void MatrixToQuaternion(const double m[3][3], double q[4]);

// Checks that the setup's matrices are rotations (orthonormal, determinant +1, to 1e-6);
// `what` gets the name of the first that is not.
bool SetupIsValid(const FrameSetup& setup, const char** what);

BodyPose ToBody(const Pose& pose, const FrameSetup& setup);

// The messages of a body pose; the velocity (which Kestrel does not estimate) is NaN and its
// covariance unknown (NaN first element), as is the pose covariance when the model has none.
Odometry ToOdometry(const BodyPose& body);
VisionPositionEstimate ToVisionPositionEstimate(const BodyPose& body);

// Fits world_to_ned and world_origin_ned (a rotation and an offset, no scale) to `count` >= 3
// surveyed points, world[i] -> ned[i], by least squares (Horn's closed form: the unit quaternion
// of the largest eigenvalue of the points' 4x4 matrix, found by Jacobi rotations). Returns false
// when fewer than 3 points are given or they are (nearly) collinear; *rms_m gets the residual.
bool FitWorldToNed(const double (*world)[3], const double (*ned)[3], int count, FrameSetup* setup, double* rms_m);

}  // namespace kestrel::mavlink

#endif  // KESTREL_MAVLINK_FRAMES_H_
