#include "kestrel/mavlink/frames.h"

#include <cmath>
#include <limits>

namespace kestrel::mavlink {
namespace {

using Matrix = double[3][3];

void Multiply(const Matrix a, const Matrix b, Matrix out) {
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) out[i][j] = a[i][0] * b[0][j] + a[i][1] * b[1][j] + a[i][2] * b[2][j];
  }
}

void MultiplyTransposed(const Matrix a, const Matrix b, Matrix out) {  // a b^T
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) out[i][j] = a[i][0] * b[j][0] + a[i][1] * b[j][1] + a[i][2] * b[j][2];
  }
}

void Apply(const Matrix m, const double v[3], double out[3]) {
  for (int i = 0; i < 3; ++i) out[i] = m[i][0] * v[0] + m[i][1] * v[1] + m[i][2] * v[2];
}

// R diag(d) R^T.
void Rotate(const Matrix r, const float d[3], Matrix out) {
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j)
      out[i][j] = r[i][0] * d[0] * r[j][0] + r[i][1] * d[1] * r[j][1] + r[i][2] * d[2] * r[j][2];
  }
}

bool IsRotation(const Matrix m) {
  Matrix mmt;
  MultiplyTransposed(m, m, mmt);
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) {
      if (!(std::fabs(mmt[i][j] - (i == j ? 1.0 : 0.0)) <= 1e-6)) return false;
    }
  }
  const double det = m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1]) -
                     m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0]) +
                     m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0]);
  return std::fabs(det - 1) <= 1e-6;
}

// Index of element (i, j), i <= j, of a 6x6 upper triangle stored row by row.
int UpperIndex(int i, int j) { return i * 6 - i * (i - 1) / 2 + (j - i); }

// The eigenvector of the largest eigenvalue of the symmetric 4x4 `a` (destroyed), by cyclic
// Jacobi rotations.
void LargestEigenvector(double a[4][4], double v[4]) {
  double e[4][4] = {{1, 0, 0, 0}, {0, 1, 0, 0}, {0, 0, 1, 0}, {0, 0, 0, 1}};
  for (int sweep = 0; sweep < 50; ++sweep) {
    double off = 0;
    for (int p = 0; p < 4; ++p) {
      for (int q = p + 1; q < 4; ++q) off += a[p][q] * a[p][q];
    }
    if (off < 1e-30) break;
    for (int p = 0; p < 4; ++p) {
      for (int q = p + 1; q < 4; ++q) {
        if (a[p][q] == 0) continue;
        const double theta = (a[q][q] - a[p][p]) / (2 * a[p][q]);
        const double t = (theta >= 0 ? 1 : -1) / (std::fabs(theta) + std::sqrt(theta * theta + 1));
        const double c = 1 / std::sqrt(t * t + 1), s = t * c;
        for (int k = 0; k < 4; ++k) {  // columns p, q
          const double akp = a[k][p], akq = a[k][q];
          a[k][p] = c * akp - s * akq;
          a[k][q] = s * akp + c * akq;
        }
        for (int k = 0; k < 4; ++k) {  // rows p, q
          const double apk = a[p][k], aqk = a[q][k];
          a[p][k] = c * apk - s * aqk;
          a[q][k] = s * apk + c * aqk;
        }
        for (int k = 0; k < 4; ++k) {
          const double ekp = e[k][p], ekq = e[k][q];
          e[k][p] = c * ekp - s * ekq;
          e[k][q] = s * ekp + c * ekq;
        }
      }
    }
  }
  int best = 0;
  for (int i = 1; i < 4; ++i) {
    if (a[i][i] > a[best][best]) best = i;
  }
  for (int k = 0; k < 4; ++k) v[k] = e[k][best];
}

}  // namespace

void QuaternionToMatrix(const double q[4], double m[3][3]) {
  const double n = std::sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
  const double w = q[0] / n, x = q[1] / n, y = q[2] / n, z = q[3] / n;
  m[0][0] = 1 - 2 * (y * y + z * z);
  m[0][1] = 2 * (x * y - w * z);
  m[0][2] = 2 * (x * z + w * y);
  m[1][0] = 2 * (x * y + w * z);
  m[1][1] = 1 - 2 * (x * x + z * z);
  m[1][2] = 2 * (y * z - w * x);
  m[2][0] = 2 * (x * z - w * y);
  m[2][1] = 2 * (y * z + w * x);
  m[2][2] = 1 - 2 * (x * x + y * y);
}

void MatrixToQuaternion(const double m[3][3], double q[4]) {
  // The largest of 4w^2, 4x^2, 4y^2, 4z^2 picks the numerically safe formula.
  const double trace = m[0][0] + m[1][1] + m[2][2];
  double w, x, y, z;
  if (trace >= m[0][0] && trace >= m[1][1] && trace >= m[2][2]) {
    const double s = 2 * std::sqrt(1 + trace);
    w = s / 4, x = (m[2][1] - m[1][2]) / s, y = (m[0][2] - m[2][0]) / s, z = (m[1][0] - m[0][1]) / s;
  } else if (m[0][0] >= m[1][1] && m[0][0] >= m[2][2]) {
    const double s = 2 * std::sqrt(1 + m[0][0] - m[1][1] - m[2][2]);
    w = (m[2][1] - m[1][2]) / s, x = s / 4, y = (m[0][1] + m[1][0]) / s, z = (m[0][2] + m[2][0]) / s;
  } else if (m[1][1] >= m[2][2]) {
    const double s = 2 * std::sqrt(1 + m[1][1] - m[0][0] - m[2][2]);
    w = (m[0][2] - m[2][0]) / s, x = (m[0][1] + m[1][0]) / s, y = s / 4, z = (m[1][2] + m[2][1]) / s;
  } else {
    const double s = 2 * std::sqrt(1 + m[2][2] - m[0][0] - m[1][1]);
    w = (m[1][0] - m[0][1]) / s, x = (m[0][2] + m[2][0]) / s, y = (m[1][2] + m[2][1]) / s, z = s / 4;
  }
  const double sign = w < 0 ? -1 : 1;
  const double n = std::sqrt(w * w + x * x + y * y + z * z);
  q[0] = sign * w / n, q[1] = sign * x / n, q[2] = sign * y / n, q[3] = sign * z / n;
}

bool SetupIsValid(const FrameSetup& setup, const char** what) {
  if (!IsRotation(setup.world_to_ned)) {
    if (what != nullptr) *what = "world_to_ned";
    return false;
  }
  if (!IsRotation(setup.camera_to_body)) {
    if (what != nullptr) *what = "camera_to_body";
    return false;
  }
  return true;
}

BodyPose ToBody(const Pose& pose, const FrameSetup& setup) {
  BodyPose body;
  body.time_usec = pose.timestamp_us > 0 ? uint64_t(pose.timestamp_us) : 0;
  body.reset_counter = uint8_t(pose.reset_counter & 0xFF);
  const double q_wc[4] = {pose.orientation[0], pose.orientation[1], pose.orientation[2], pose.orientation[3]};
  Matrix r_wc, r_nc, r_nb;
  QuaternionToMatrix(q_wc, r_wc);
  Multiply(setup.world_to_ned, r_wc, r_nc);
  MultiplyTransposed(r_nc, setup.camera_to_body, r_nb);
  const double p_world[3] = {pose.position[0], pose.position[1], pose.position[2]};
  double camera_ned[3], lever[3];
  Apply(setup.world_to_ned, p_world, camera_ned);
  Apply(r_nb, setup.camera_in_body, lever);
  for (int i = 0; i < 3; ++i) body.position_ned[i] = camera_ned[i] + setup.world_origin_ned[i] - lever[i];
  MatrixToQuaternion(r_nb, body.q_ned_body);
  body.roll = std::atan2(r_nb[2][1], r_nb[2][2]);
  body.pitch = std::asin(r_nb[2][0] > 1 ? -1.0 : (r_nb[2][0] < -1 ? 1.0 : -r_nb[2][0]));
  body.yaw = std::atan2(r_nb[1][0], r_nb[0][0]);
  body.covariance_known = pose.covariance_known;
  if (pose.covariance_known) {
    Matrix position, orientation;
    Rotate(setup.world_to_ned, pose.position_variance, position);
    Rotate(setup.camera_to_body, pose.orientation_variance, orientation);
    for (int i = 0; i < 3; ++i) {
      for (int j = i; j < 3; ++j) {
        body.pose_covariance[UpperIndex(i, j)] = float(position[i][j]);
        body.pose_covariance[UpperIndex(i + 3, j + 3)] = float(orientation[i][j]);
      }
    }
  } else {
    body.pose_covariance[0] = std::numeric_limits<float>::quiet_NaN();
  }
  return body;
}

Odometry ToOdometry(const BodyPose& body) {
  const float nan = std::numeric_limits<float>::quiet_NaN();
  Odometry m;
  m.time_usec = body.time_usec;
  m.frame_id = kMavFrameLocalNed;
  m.child_frame_id = kMavFrameBodyFrd;
  m.x = float(body.position_ned[0]);
  m.y = float(body.position_ned[1]);
  m.z = float(body.position_ned[2]);
  for (int i = 0; i < 4; ++i) m.q[i] = float(body.q_ned_body[i]);
  m.vx = m.vy = m.vz = nan;
  m.rollspeed = m.pitchspeed = m.yawspeed = nan;
  for (int i = 0; i < 21; ++i) m.pose_covariance[i] = body.pose_covariance[i];
  m.velocity_covariance[0] = nan;
  m.reset_counter = body.reset_counter;
  m.estimator_type = kMavEstimatorTypeVision;
  m.quality = 0;
  return m;
}

VisionPositionEstimate ToVisionPositionEstimate(const BodyPose& body) {
  VisionPositionEstimate m;
  m.usec = body.time_usec;
  m.x = float(body.position_ned[0]);
  m.y = float(body.position_ned[1]);
  m.z = float(body.position_ned[2]);
  m.roll = float(body.roll);
  m.pitch = float(body.pitch);
  m.yaw = float(body.yaw);
  for (int i = 0; i < 21; ++i) m.covariance[i] = body.pose_covariance[i];
  m.reset_counter = body.reset_counter;
  return m;
}

bool FitWorldToNed(const double (*world)[3], const double (*ned)[3], int count, FrameSetup* setup, double* rms_m) {
  if (count < 3 || setup == nullptr) return false;
  double cw[3] = {0, 0, 0}, cn[3] = {0, 0, 0};
  for (int i = 0; i < count; ++i) {
    for (int k = 0; k < 3; ++k) cw[k] += world[i][k] / count, cn[k] += ned[i][k] / count;
  }
  // Collinearity: the largest cross product of two centred world points against their spread.
  double spread = 0, area = 0;
  for (int i = 0; i < count; ++i) {
    double a[3];
    for (int k = 0; k < 3; ++k) a[k] = world[i][k] - cw[k];
    spread = std::fmax(spread, a[0] * a[0] + a[1] * a[1] + a[2] * a[2]);
    for (int j = i + 1; j < count; ++j) {
      double b[3];
      for (int k = 0; k < 3; ++k) b[k] = world[j][k] - cw[k];
      const double c[3] = {a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]};
      area = std::fmax(area, std::sqrt(c[0] * c[0] + c[1] * c[1] + c[2] * c[2]));
    }
  }
  if (!(spread > 0) || area < 1e-6 * spread) return false;
  double s[3][3] = {{0, 0, 0}, {0, 0, 0}, {0, 0, 0}};  // sum of (world - cw)(ned - cn)^T
  for (int i = 0; i < count; ++i) {
    for (int a = 0; a < 3; ++a) {
      for (int b = 0; b < 3; ++b) s[a][b] += (world[i][a] - cw[a]) * (ned[i][b] - cn[b]);
    }
  }
  const double sxx = s[0][0], sxy = s[0][1], sxz = s[0][2], syx = s[1][0], syy = s[1][1], syz = s[1][2], szx = s[2][0],
               szy = s[2][1], szz = s[2][2];
  double n[4][4] = {{sxx + syy + szz, syz - szy, szx - sxz, sxy - syx},
                    {syz - szy, sxx - syy - szz, sxy + syx, szx + sxz},
                    {szx - sxz, sxy + syx, -sxx + syy - szz, syz + szy},
                    {sxy - syx, szx + sxz, syz + szy, -sxx - syy + szz}};
  double q[4];
  LargestEigenvector(n, q);
  QuaternionToMatrix(q, setup->world_to_ned);
  double rotated[3];
  Apply(setup->world_to_ned, cw, rotated);
  for (int k = 0; k < 3; ++k) setup->world_origin_ned[k] = cn[k] - rotated[k];
  if (rms_m != nullptr) {
    double sum = 0;
    for (int i = 0; i < count; ++i) {
      double p[3];
      Apply(setup->world_to_ned, world[i], p);
      for (int k = 0; k < 3; ++k) {
        const double d = p[k] + setup->world_origin_ned[k] - ned[i][k];
        sum += d * d;
      }
    }
    *rms_m = std::sqrt(sum / count);
  }
  return true;
}

}  // namespace kestrel::mavlink
