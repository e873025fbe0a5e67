// Metrics against hand-computed cases, the two learning-free baselines, the CSV and the plots.
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <sstream>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "tests/trainer/test_data.h"
#include "trainer/eval/metrics.h"
#include "trainer/eval/plots.h"

namespace kestrel::eval {
namespace {

namespace fs = std::filesystem;
using geometry::CameraPose;
using kestrel::testing::ScratchDir;
using kestrel::testing::SharedData;

CameraPose Pose(double x, double y, double z, double yaw_deg = 0) {
  CameraPose pose;
  pose.position = Eigen::Vector3d(x, y, z);
  pose.orientation = Eigen::Quaterniond(Eigen::AngleAxisd(yaw_deg * M_PI / 180, Eigen::Vector3d::UnitY()));
  return pose;
}

TEST(MetricsTest, SummaryOfHandComputedErrors) {
  // Errors (m, deg): (0.1, 1), (0.3, 1), (0.4, 4), (6, 3): medians 0.35 m and 2 deg.
  const std::vector<CameraPose> truth = {Pose(0, 0, 0), Pose(1, 0, 0), Pose(0, 2, 0), Pose(0, 0, 0, 10)};
  const std::vector<CameraPose> predicted = {Pose(0.1, 0, 0, 1), Pose(1, 0.3, 0, -1), Pose(0, 2, 0.4, 4),
                                             Pose(0, 6, 0, 13)};
  const std::vector<FrameError> errors = ComputeFrameErrors(truth, predicted);
  ASSERT_EQ(errors.size(), 4u);
  EXPECT_NEAR(errors[1].position_m, 0.3, 1e-12);
  EXPECT_NEAR(errors[1].orientation_deg, 1, 1e-9);
  EXPECT_NEAR(errors[3].orientation_deg, 3, 1e-9);
  const ErrorSummary summary = Summarize(errors);
  EXPECT_EQ(summary.frames, 4);
  EXPECT_NEAR(summary.median_position_m, 0.35, 1e-12);
  EXPECT_NEAR(summary.median_orientation_deg, 2, 1e-9);
  EXPECT_NEAR(summary.mean_position_m, (0.1 + 0.3 + 0.4 + 6) / 4, 1e-12);
  EXPECT_NEAR(summary.mean_orientation_deg, 9.0 / 4, 1e-9);
  EXPECT_DOUBLE_EQ(summary.within_025m_2deg, 0.25);  // frame 0 only
  EXPECT_DOUBLE_EQ(summary.within_05m_5deg, 0.75);   // frames 0, 1, 2
  EXPECT_DOUBLE_EQ(summary.within_5m_10deg, 0.75);   // 6 m is out
  const nlohmann::json json = ToJson(summary);
  EXPECT_EQ(json.at("frames"), 4);
  EXPECT_DOUBLE_EQ(json.at("median_position_m").get<double>(), summary.median_position_m);
  for (const char* key : {"median_orientation_deg", "mean_position_m", "mean_orientation_deg", "within_025m_2deg",
                          "within_05m_5deg", "within_5m_10deg"}) {
    EXPECT_TRUE(json.contains(key)) << key;
  }
  // Odd count: the middle value.
  EXPECT_NEAR(Summarize({errors[0], errors[1], errors[3]}).median_position_m, 0.3, 1e-12);
  EXPECT_THROW(Summarize({}), std::invalid_argument);
  EXPECT_THROW(ComputeFrameErrors(truth, {predicted[0]}), std::invalid_argument);
}

TEST(MetricsTest, MeanPoseAveragesRotationsWhateverTheirSign) {
  CameraPose a = Pose(0, 0, 0, 20);
  CameraPose b = Pose(2, 4, 6, -20);
  b.orientation.coeffs() = -b.orientation.coeffs();  // the same rotation, other hemisphere
  const CameraPose mean = MeanPose({a, b, Pose(1, -1, 0, 30), Pose(1, 0, 3, -30)});
  EXPECT_LT((mean.position - Eigen::Vector3d(1, 0.75, 2.25)).norm(), 1e-12);
  EXPECT_LT(geometry::OrientationErrorDeg(mean.orientation, Eigen::Quaterniond::Identity()), 1e-6);
  EXPECT_GE(mean.orientation.w(), 0);
  EXPECT_THROW(MeanPose({}), std::invalid_argument);
}

TEST(MetricsTest, NearestPoseBoundTakesEachQuantityFromItsOwnNearestFrame) {
  data::Dataset train;
  for (const CameraPose& pose : {Pose(0, 0, 0, 40), Pose(3, 0, 0, 5)}) {
    data::FrameRecord frame;
    frame.pose = pose;
    train.frames.push_back(frame);
  }
  data::Dataset test;
  for (const CameraPose& pose : {Pose(0.5, 0, 0, 0), Pose(3, 4, 0, 42)}) {
    data::FrameRecord frame;
    frame.pose = pose;
    test.frames.push_back(frame);
  }
  const std::vector<FrameError> bound = NearestTrainingPoseBound(train, test);
  ASSERT_EQ(bound.size(), 2u);
  // Frame 0: nearest in position is training frame 0 (0.5 m), in orientation frame 1 (5 deg).
  EXPECT_NEAR(bound[0].position_m, 0.5, 1e-12);
  EXPECT_NEAR(bound[0].orientation_deg, 5, 1e-9);
  // Frame 1: 4 m from frame 1, 2 deg from frame 0.
  EXPECT_NEAR(bound[1].position_m, 4, 1e-12);
  EXPECT_NEAR(bound[1].orientation_deg, 2, 1e-9);
  EXPECT_THROW(NearestTrainingPoseBound(data::Dataset{}, test), std::invalid_argument);
}

TEST(MetricsTest, SharedOffsetIsOneShiftAndOneTurnInTheCameraAxes) {
  // Truth at other places and headings; every prediction moved by the same vector plus
  // +-0.1 m along z, and turned by the same 10 deg about the camera's own y axis.
  const Eigen::Vector3d shift(0.5, -1, 0.2);
  const Eigen::Quaterniond turn(Eigen::AngleAxisd(10 * M_PI / 180, Eigen::Vector3d::UnitY()));
  std::vector<CameraPose> truth;
  std::vector<CameraPose> predicted;
  for (int i = 0; i < 6; ++i) {
    CameraPose pose = Pose(i, 2 - i, 0.5 * i, 25 * i);
    pose.orientation = Eigen::AngleAxisd(0.2 * i, Eigen::Vector3d::UnitX()) * pose.orientation;
    truth.push_back(pose);
    pose.position += shift + Eigen::Vector3d(0, 0, i % 2 == 0 ? 0.1 : -0.1);
    pose.orientation = pose.orientation * turn;
    predicted.push_back(pose);
  }
  const SharedOffset offset = ComputeSharedOffset(truth, predicted);
  EXPECT_LT((offset.position_m - shift).norm(), 1e-12);
  EXPECT_LT(geometry::OrientationErrorDeg(offset.orientation, turn), 1e-6);
  EXPECT_NEAR(offset.without.median_position_m, 0.1, 1e-12) << "what is not shared stays";
  EXPECT_LT(offset.without.median_orientation_deg, 1e-5);
  const nlohmann::json json = ToJson(offset);
  EXPECT_NEAR(json.at("orientation_deg").get<double>(), 10, 1e-6);
  EXPECT_NEAR(json.at("orientation_axis_camera").at(1).get<double>(), 1, 1e-9);
  EXPECT_THROW(ComputeSharedOffset(truth, {predicted[0]}), std::invalid_argument);
  EXPECT_THROW(ComputeSharedOffset({}, {}), std::invalid_argument);
}

TEST(MetricsTest, BaselinesOnRedKitchen) {
  const fs::path root = SharedData() / "7scenes-redkitchen";
  data::Dataset train = data::LoadDataset(root, data::Split::kTrain);
  data::Dataset test = data::LoadDataset(root, data::Split::kTest);
  // Every 10th frame keeps the test fast.
  const auto thin = [](data::Dataset* dataset) {
    std::vector<data::FrameRecord> kept;
    for (size_t i = 0; i < dataset->frames.size(); i += 10) kept.push_back(dataset->frames[i]);
    dataset->frames = kept;
  };
  thin(&train);
  thin(&test);
  const ErrorSummary mean = Summarize(ComputeFrameErrors(Poses(test), MeanPoseBaseline(train, test)));
  const ErrorSummary nearest = Summarize(ComputeFrameErrors(Poses(test), NearestThumbnailBaseline(train, test)));
  EXPECT_EQ(mean.frames, 15);
  EXPECT_GT(mean.median_position_m, 0);
  EXPECT_LT(nearest.median_position_m, mean.median_position_m) << "the images carry information";
  const ErrorSummary bound = Summarize(NearestTrainingPoseBound(train, test));
  EXPECT_LE(bound.median_position_m, nearest.median_position_m);
  EXPECT_LE(bound.median_orientation_deg, nearest.median_orientation_deg);
  EXPECT_GT(bound.median_position_m, 0) << "seq-02 does not retrace seq-01's poses";
  // A training frame is its own nearest neighbour.
  const std::vector<CameraPose> self = NearestThumbnailBaseline(train, train);
  for (size_t i = 0; i < self.size(); ++i) {
    EXPECT_EQ(self[i].position, train.frames[i].pose.position) << i;
  }
}

TEST(MetricsTest, NearestThumbnailIgnoresBrightness) {
  ScratchDir dir;
  std::string train_list;
  std::string test_list;
  for (int i = 0; i < 3; ++i) {
    cv::Mat image(120, 160, CV_8UC3, cv::Scalar::all(60));
    cv::rectangle(image, cv::Rect(10 + 45 * i, 30, 40, 60), cv::Scalar::all(200), cv::FILLED);
    cv::imwrite((dir.path() / ("train" + std::to_string(i) + ".png")).string(), image);
    cv::imwrite((dir.path() / ("test" + std::to_string(i) + ".png")).string(), image * 0.8 + cv::Scalar::all(30));
    train_list += "train" + std::to_string(i) + ".png " + std::to_string(i) + " 0 0 1 0 0 0\n";
    test_list += "test" + std::to_string(i) + ".png 9 9 9 1 0 0 0\n";
  }
  dir.Write("poses_train.txt", train_list);
  dir.Write("poses_test.txt", test_list);
  const data::Dataset train = data::LoadDataset(dir.path(), data::Split::kTrain);
  const data::Dataset test = data::LoadDataset(dir.path(), data::Split::kTest);
  const std::vector<CameraPose> predicted = NearestThumbnailBaseline(train, test);
  ASSERT_EQ(predicted.size(), 3u);
  for (int i = 0; i < 3; ++i) EXPECT_EQ(predicted[i].position.x(), i);
}

TEST(MetricsTest, FrameCsv) {
  ScratchDir dir;
  data::Dataset dataset;
  data::FrameRecord frame;
  frame.recording = "seq-01";
  frame.frame_number = 7;
  frame.image = "seq-01/frame, 7.png";
  frame.pose = Pose(1, 2, 3);
  dataset.frames = {frame};
  const fs::path csv = dir.path() / "frames.csv";
  WriteFrameCsv(csv, dataset, {Pose(1, 2, 3.5, 90)});
  std::ifstream in(csv);
  std::string header;
  std::string row;
  std::getline(in, header);
  std::getline(in, row);
  EXPECT_EQ(header.substr(0, 37), "recording,frame_number,image,true_x,t");
  EXPECT_EQ(row.substr(0, 33), "seq-01,7,\"seq-01/frame, 7.png\",1,");
  EXPECT_NE(row.find(",0.5,90"), std::string::npos) << row;
  EXPECT_THROW(WriteFrameCsv(csv, dataset, {}), std::invalid_argument);
  EXPECT_THROW(WriteFrameCsv(dir.path() / "absent" / "x.csv", dataset, {Pose(0, 0, 0)}), std::runtime_error);
}

// Pixels of a colour (BGR) in a plot, with a small tolerance for anti-aliasing.
int CountColour(const cv::Mat& image, const cv::Vec3b& colour) {
  cv::Mat mask;
  cv::inRange(image, cv::Scalar(colour[0] - 8, colour[1] - 8, colour[2] - 8),
              cv::Scalar(colour[0] + 8, colour[1] + 8, colour[2] + 8), mask);
  return cv::countNonZero(mask);
}

TEST(PlotsTest, ErrorCurvesShowBothSeriesInBothPanels) {
  ScratchDir dir;
  std::vector<EpochErrors> epochs;
  for (int e = 1; e <= 20; ++e) {
    epochs.push_back({e, 2.0 / e, 40.0 / e, 2.5 / std::sqrt(e), 50.0 / std::sqrt(e)});
  }
  epochs[4].test_position_m = NAN;  // not measured that epoch
  const fs::path png = dir.path() / "errors.png";
  PlotErrorCurves(epochs, png, "RedKitchen: median errors");
  const cv::Mat image = cv::imread(png.string());
  ASSERT_FALSE(image.empty());
  EXPECT_EQ(image.cols, 1240);
  const cv::Vec3b blue(178, 114, 0);
  const cv::Vec3b orange(0, 159, 230);
  for (const cv::Rect panel : {cv::Rect(0, 0, 620, 520), cv::Rect(620, 0, 620, 520)}) {
    EXPECT_GT(CountColour(image(panel), blue), 300) << "train curve";
    EXPECT_GT(CountColour(image(panel), orange), 300) << "test curve";
  }
  EXPECT_THROW(PlotErrorCurves({}, png, "none"), std::invalid_argument);
  EXPECT_THROW(PlotErrorCurves(epochs, dir.path() / "absent" / "e.png", "x"), std::runtime_error);
}

TEST(PlotsTest, TrajectoryOfRedKitchen) {
  ScratchDir dir;
  const fs::path root = SharedData() / "7scenes-redkitchen";
  data::LoadOptions labels_only;
  labels_only.require_images = false;
  const std::vector<CameraPose> train =
      Poses(data::LoadDataset(root, data::Split::kTrain, data::DatasetFormat::kAuto, labels_only));
  const std::vector<CameraPose> test =
      Poses(data::LoadDataset(root, data::Split::kTest, data::DatasetFormat::kAuto, labels_only));
  std::vector<CameraPose> predicted = test;
  for (size_t i = 0; i < predicted.size(); ++i) predicted[i].position += Eigen::Vector3d(0.1, 0, 0.1 * std::sin(i));
  const fs::path png = dir.path() / "trajectory.png";
  PlotTrajectory(train, test, predicted, png, "RedKitchen: seq-02 predictions");
  const cv::Mat image = cv::imread(png.string());
  ASSERT_FALSE(image.empty());
  EXPECT_GT(CountColour(image, cv::Vec3b(150, 150, 150)), 500) << "training centres";
  EXPECT_GT(CountColour(image, cv::Vec3b(115, 158, 0)), 300) << "test centres";
  EXPECT_GT(CountColour(image, cv::Vec3b(0, 94, 213)), 300) << "predictions";
  EXPECT_THROW(PlotTrajectory(train, test, {test[0]}, png, "x"), std::invalid_argument);
  PlotTrajectory(train, test, {}, dir.path() / "truth.png", "ground truth only");
  EXPECT_FALSE(cv::imread((dir.path() / "truth.png").string()).empty());
}

}  // namespace
}  // namespace kestrel::eval
