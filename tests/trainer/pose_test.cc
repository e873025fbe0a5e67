// The pose conventions of trainer/geometry/pose.h (docs/architecture.md, "Pose conventions").
#include "trainer/geometry/pose.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <vector>

#include <Eigen/Eigenvalues>
#include <opencv2/imgproc.hpp>

namespace kestrel::geometry {
namespace {

constexpr double kDeg = M_PI / 180.0;

Eigen::Quaterniond RandomQuaternion(std::mt19937_64& rng) {
  std::normal_distribution<double> normal;
  return Eigen::Quaterniond(normal(rng), normal(rng), normal(rng), normal(rng)).normalized();
}

// The rotation matrix of a unit quaternion (w, x, y, z) written out by hand, to check Eigen's
// use against the textbook formula.
Eigen::Matrix3d HandRotation(double w, double x, double y, double z) {
  Eigen::Matrix3d r;
  r << 1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y),  //
      2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x),   //
      2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y);
  return r;
}

TEST(PoseTest, QuaternionMatrixRoundTrip) {
  std::mt19937_64 rng(7);
  for (int i = 0; i < 200; ++i) {
    CameraPose pose;
    pose.orientation = CanonicalQuaternion(RandomQuaternion(rng));
    pose.position = Eigen::Vector3d::Random() * 10;
    const Eigen::Matrix4d t = CameraToWorld(pose);
    const Eigen::Quaterniond& q = pose.orientation;
    EXPECT_LT((t.topLeftCorner<3, 3>() - HandRotation(q.w(), q.x(), q.y(), q.z())).norm(), 1e-12);
    const CameraPose back = PoseFromCameraToWorld(t);
    EXPECT_LT((back.position - pose.position).norm(), 1e-12);
    EXPECT_LT((back.orientation.coeffs() - q.coeffs()).norm(), 1e-12) << "same representative, w >= 0";
    EXPECT_GE(back.orientation.w(), 0);
  }
}

TEST(PoseTest, NonOrthonormalMatrixIsProjectedOntoTheNearestRotation) {
  // A 7-Scenes matrix (frame 150 of RedKitchen) as shipped: not orthonormal.
  Eigen::Matrix4d t;
  t << 7.0352107e-001, 3.1905547e-001, -6.3492483e-001, -9.1287065e-001,  //
      -3.7097296e-001, 9.2696339e-001, 5.4754097e-002, -3.4388667e-001,   //
      6.0605687e-001, 1.9703214e-001, 7.7053267e-001, 7.5986093e-001,     //
      0, 0, 0, 1;
  const CameraPose pose = PoseFromCameraToWorld(t);
  const Eigen::Matrix3d r = pose.orientation.toRotationMatrix();
  EXPECT_LT((r * r.transpose() - Eigen::Matrix3d::Identity()).norm(), 1e-12);
  // Its singular values are ~0.99993 (KinectFusion drift, not just rounding), so r differs from
  // the block by ~6e-5. The nearest rotation is the polar factor: r^T T is symmetric positive
  // definite.
  const Eigen::Matrix3d stretch = r.transpose() * t.topLeftCorner<3, 3>();
  EXPECT_LT((stretch - stretch.transpose()).cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_GT(stretch.selfadjointView<Eigen::Lower>().eigenvalues().minCoeff(), 0.999);
  EXPECT_LT((r - t.topLeftCorner<3, 3>()).cwiseAbs().maxCoeff(), 2e-4);
  EXPECT_NEAR(pose.position.x(), -9.1287065e-001, 1e-15);
  EXPECT_NEAR(pose.position.z(), 7.5986093e-001, 1e-15);
}

TEST(PoseTest, CambridgeQuaternionIsWorldToCamera) {
  // KingsCollege seq8/frame00064: X Y Z W P Q R.
  const Eigen::Vector3d centre(-151.4375, -1.722406, -174.1425);
  const Eigen::Quaterniond q_cw(0.744520, -0.070854, 0.659059, -0.079446);
  const CameraPose pose = PoseFromCambridge(centre, q_cw);
  const Eigen::Quaterniond n = q_cw.normalized();
  const Eigen::Matrix3d r_cw = HandRotation(n.w(), n.x(), n.y(), n.z());
  // A world point seen by the camera: X_c = R_cw (X - c) must equal R_wc^T (X - c).
  const Eigen::Vector3d world(-140, 3, -160);
  const Eigen::Vector3d expected = r_cw * (world - centre);
  const Eigen::Vector3d seen = pose.orientation.toRotationMatrix().transpose() * (world - centre);
  EXPECT_LT((seen - expected).norm(), 1e-9);
  EXPECT_GE(pose.orientation.w(), 0);
  EXPECT_LT((CambridgeQuaternion(pose).coeffs() - n.coeffs()).norm(), 1e-12) << "round trip (w > 0 here)";
}

TEST(PoseTest, AngleMetricMatchesHandComputedCases) {
  const Eigen::Quaterniond identity = Eigen::Quaterniond::Identity();
  const auto about = [](double deg, const Eigen::Vector3d& axis) {
    return Eigen::Quaterniond(Eigen::AngleAxisd(deg * kDeg, axis.normalized()));
  };
  EXPECT_NEAR(OrientationErrorDeg(identity, identity), 0, 1e-6);
  EXPECT_NEAR(OrientationErrorDeg(identity, about(90, Eigen::Vector3d::UnitX())), 90, 1e-9);
  EXPECT_NEAR(OrientationErrorDeg(identity, about(180, Eigen::Vector3d::UnitY())), 180, 1e-9);
  EXPECT_NEAR(OrientationErrorDeg(about(30, Eigen::Vector3d::UnitZ()), about(-15, Eigen::Vector3d::UnitZ())), 45, 1e-9);
  // (w, x, y, z) = (cos 5 deg, sin 5 deg, 0, 0) is a 10 degree turn.
  EXPECT_NEAR(OrientationErrorDeg(identity, Eigen::Quaterniond(std::cos(5 * kDeg), std::sin(5 * kDeg), 0, 0)), 10,
              1e-9);
  // Not normalised, and the other hemisphere: still 10 degrees.
  EXPECT_NEAR(OrientationErrorDeg(Eigen::Quaterniond(3, 0, 0, 0),
                                  Eigen::Quaterniond(-2 * std::cos(5 * kDeg), -2 * std::sin(5 * kDeg), 0, 0)),
              10, 1e-9);
  // 200 degrees about an axis is 160 the short way.
  EXPECT_NEAR(OrientationErrorDeg(identity, about(200, Eigen::Vector3d(1, 2, 3))), 160, 1e-9);
  // |c1 - c2|: a 3-4-5 triangle.
  CameraPose a;
  CameraPose b;
  b.position = Eigen::Vector3d(3, 4, 0);
  EXPECT_DOUBLE_EQ(PositionError(a, b), 5);
}

TEST(PoseTest, CanonicalQuaternionPicksTheUpperHemisphere) {
  const Eigen::Quaterniond q = CanonicalQuaternion(Eigen::Quaterniond(-0.5, 0.5, -0.5, 0.5));
  EXPECT_DOUBLE_EQ(q.w(), 0.5);
  EXPECT_DOUBLE_EQ(q.x(), -0.5);
  EXPECT_DOUBLE_EQ(q.y(), 0.5);
  EXPECT_DOUBLE_EQ(q.z(), -0.5);
  // w == 0: the first non-zero of x, y, z becomes positive.
  const Eigen::Quaterniond half_turn = CanonicalQuaternion(Eigen::Quaterniond(0, 0, -0.6, 0.8));
  EXPECT_EQ(half_turn.w(), 0);
  EXPECT_DOUBLE_EQ(half_turn.y(), 0.6);
  EXPECT_DOUBLE_EQ(half_turn.z(), -0.8);
  // Normalises.
  const Eigen::Quaterniond scaled = CanonicalQuaternion(Eigen::Quaterniond(0, 0, 0, -4));
  EXPECT_DOUBLE_EQ(scaled.z(), 1);
  // Both signs of a rotation map to one representative.
  std::mt19937_64 rng(3);
  for (int i = 0; i < 50; ++i) {
    const Eigen::Quaterniond r = RandomQuaternion(rng);
    const Eigen::Quaterniond minus(-r.w(), -r.x(), -r.y(), -r.z());
    EXPECT_LT((CanonicalQuaternion(r).coeffs() - CanonicalQuaternion(minus).coeffs()).norm(), 1e-15);
    EXPECT_GE(CanonicalQuaternion(minus).w(), 0);
  }
}

// The rotation label (docs/architecture.md): world points projected through the rolled label land where
// OpenCV's getRotationMatrix2D moves their pixels in the original image. 7-Scenes intrinsics.
TEST(PoseTest, RolledLabelProjectsWhereTheRotatedImageShowsThePoints) {
  const double f = 585;
  const cv::Point2f principal(320, 240);
  const auto project = [&](const CameraPose& pose, const Eigen::Vector3d& world) {
    const Eigen::Vector3d c = pose.orientation.toRotationMatrix().transpose() * (world - pose.position);
    return Eigen::Vector2d(f * c.x() / c.z() + principal.x, f * c.y() / c.z() + principal.y);
  };
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> uniform(-1, 1);
  double worst_px = 0;
  for (int trial = 0; trial < 20; ++trial) {
    CameraPose pose;
    pose.orientation = CanonicalQuaternion(RandomQuaternion(rng));
    pose.position = Eigen::Vector3d(uniform(rng), uniform(rng), uniform(rng));
    for (double theta_deg : {-20.0, -7.5, 3.0, 12.0, 20.0}) {
      const CameraPose rolled = RollCamera(pose, theta_deg * kDeg);
      EXPECT_LT((rolled.position - pose.position).norm(), 1e-15) << "the position does not change";
      EXPECT_NEAR(OrientationErrorDeg(pose.orientation, rolled.orientation), std::abs(theta_deg), 1e-6);
      const cv::Mat m = cv::getRotationMatrix2D(principal, theta_deg, 1.0);
      for (int k = 0; k < 10; ++k) {
        // A point 1-5 m in front of the camera, inside the image.
        const Eigen::Vector3d in_camera(uniform(rng) * 1.5, uniform(rng) * 1.1, 3 + 2 * uniform(rng));
        const Eigen::Vector3d world = pose.orientation.toRotationMatrix() * in_camera + pose.position;
        const Eigen::Vector2d pixel = project(pose, world);
        const Eigen::Vector2d moved(
            m.at<double>(0, 0) * pixel.x() + m.at<double>(0, 1) * pixel.y() + m.at<double>(0, 2),
            m.at<double>(1, 0) * pixel.x() + m.at<double>(1, 1) * pixel.y() + m.at<double>(1, 2));
        worst_px = std::max(worst_px, (project(rolled, world) - moved).norm());
      }
    }
  }
  EXPECT_LT(worst_px, 0.5);
  EXPECT_LT(worst_px, 1e-6) << "exact up to rounding";
}

TEST(PoseTest, RollSignIsCounterClockwiseOnScreen) {
  // A point to the right of the centre moves up (smaller v) when the image turns
  // counter-clockwise; the rolled camera must see it there.
  CameraPose pose;
  const Eigen::Vector3d world(1, 0, 4);  // right of the optical axis
  const CameraPose rolled = RollCamera(pose, 30 * kDeg);
  const Eigen::Vector3d seen = rolled.orientation.toRotationMatrix().transpose() * world;
  EXPECT_GT(seen.x(), 0);
  EXPECT_LT(seen.y(), 0) << "y is down: the point is now above the centre";
}

}  // namespace
}  // namespace kestrel::geometry
