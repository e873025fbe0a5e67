// The exporter's pose covariance (mean squared held-out errors) and its refusal of positions the
// Q15.16 output cannot hold.
#include <gtest/gtest.h>

#include <cmath>
#include <string>
#include <vector>

#include "trainer/export/exporter.h"

namespace kestrel::exporter {
namespace {

geometry::CameraPose PoseAt(double x, double y, double z, const Eigen::Quaterniond& q) {
  geometry::CameraPose p;
  p.position = Eigen::Vector3d(x, y, z);
  p.orientation = q;
  return p;
}

TEST(ExportCovariance, MeanSquaredErrorsPerWorldAndCameraAxis) {
  const Eigen::Quaterniond base(Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, 3).normalized()));
  std::vector<geometry::CameraPose> truth, predicted;
  // Two frames: position errors (0.1, -0.2, 0.3) and (-0.3, 0, 0.1); orientation errors of
  // 0.02 rad about the camera's x, then 0.04 rad about its z (applied on the camera side).
  truth.push_back(PoseAt(1, 2, 3, base));
  predicted.push_back(
      PoseAt(1.1, 1.8, 3.3, base * Eigen::Quaterniond(Eigen::AngleAxisd(0.02, Eigen::Vector3d::UnitX()))));
  truth.push_back(PoseAt(-5, 0, 2, base.conjugate()));
  predicted.push_back(
      PoseAt(-5.3, 0, 2.1, base.conjugate() * Eigen::Quaterniond(Eigen::AngleAxisd(-0.04, Eigen::Vector3d::UnitZ()))));
  const PoseVariances v = PoseErrorVariances(predicted, truth);
  EXPECT_TRUE(v.known);
  EXPECT_EQ(v.held_out_frames, 2);
  EXPECT_NEAR(v.position[0], (0.01 + 0.09) / 2, 1e-6);
  EXPECT_NEAR(v.position[1], 0.04 / 2, 1e-6);
  EXPECT_NEAR(v.position[2], (0.09 + 0.01) / 2, 1e-6);
  EXPECT_NEAR(v.orientation[0], 0.0004 / 2, 1e-9);
  EXPECT_NEAR(v.orientation[1], 0.0, 1e-9);
  EXPECT_NEAR(v.orientation[2], 0.0016 / 2, 1e-9);
  EXPECT_THROW(PoseErrorVariances({}, {}), std::invalid_argument);
}

TEST(ExportCovariance, RefusesPositionsOutsideTheQ15_16Range) {
  data::Dataset dataset;
  data::FrameRecord frame;
  frame.image = "seq-01/frame-000007.color.png";
  frame.pose = PoseAt(10, -29999, 5, Eigen::Quaterniond::Identity());
  dataset.frames.push_back(frame);
  EXPECT_NO_THROW(CheckPositionRange(dataset, "calibration data D"));
  frame.pose = PoseAt(10, 20, -41000.5, Eigen::Quaterniond::Identity());  // e.g. raw UTM northings
  dataset.frames.push_back(frame);
  try {
    CheckPositionRange(dataset, "calibration data D");
    FAIL() << "no error";
  } catch (const std::runtime_error& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("calibration data D: seq-01/frame-000007.color.png has its camera at -41000.5 m on axis z"),
              std::string::npos)
        << m;
    EXPECT_NE(m.find("Q15.16"), std::string::npos) << m;
    EXPECT_NE(m.find("recentre the coordinates"), std::string::npos) << m;
  }
}

}  // namespace
}  // namespace kestrel::exporter
