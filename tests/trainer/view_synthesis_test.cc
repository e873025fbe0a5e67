// New views of real frames: intrinsics and depth found by the loaders, the homography of a turned
// camera against the roll augmentation, the depth warp against the real later frame, the
// identity warp, and the loader's labels and refusals for the new views.
#include "trainer/data/view_synthesis.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "tests/trainer/test_data.h"
#include "trainer/data/batch_loader.h"
#include "trainer/data/bgr_frame.h"
#include "trainer/data/dataset.h"

namespace kestrel::data {
namespace {

namespace fs = std::filesystem;
using kestrel::testing::ScratchDir;
using kestrel::testing::SharedData;

constexpr double kDeg = M_PI / 180.0;

const Dataset& RedKitchenTrain() {
  static const Dataset dataset = LoadDataset(SharedData() / "7scenes-redkitchen", Split::kTrain);
  return dataset;
}

cv::Mat Image(const FrameRecord& frame) { return cv::imread(frame.image.string(), cv::IMREAD_COLOR); }

// Mean absolute difference per channel value over the pixels of `mask`.
double MeanAbsDifference(const cv::Mat& a, const cv::Mat& b, const cv::Mat& mask) {
  cv::Mat difference;
  cv::absdiff(a, b, difference);
  const cv::Scalar mean = cv::mean(difference, mask);
  return (mean[0] + mean[1] + mean[2]) / 3.0;
}

TEST(ViewSynthesisTest, SevenScenesFramesHaveIntrinsicsAndDepth) {
  const Dataset& dataset = RedKitchenTrain();
  EXPECT_EQ(dataset.frames_with_depth, int(dataset.frames.size()));
  EXPECT_NE(dataset.intrinsics_from.find("camera-intrinsics.txt"), std::string::npos) << dataset.intrinsics_from;
  const FrameRecord& frame = dataset.frames[7];
  ASSERT_TRUE(frame.camera.has_value());
  EXPECT_EQ(frame.camera->fx, 585);
  EXPECT_EQ(frame.camera->cx, 320);
  EXPECT_EQ(frame.depth.filename().string(), "frame-000007.depth.png");

  // Without camera-intrinsics.txt a 7-Scenes folder takes the dataset's published camera; the
  // format sample has neither depth nor the file.
  const Dataset sample = LoadDataset(SharedData() / "7scenes-format-sample", Split::kAll);
  EXPECT_EQ(sample.frames_with_depth, 0);
  ASSERT_TRUE(sample.frames[0].camera.has_value());
  EXPECT_EQ(sample.frames[0].camera->fy, 585);
  EXPECT_EQ(sample.frames[0].camera->width, 640);
  EXPECT_NE(sample.intrinsics_from.find("published"), std::string::npos) << sample.intrinsics_from;

  // Cambridge labels have none, unless given.
  LoadOptions labels_only;
  labels_only.require_images = false;
  const Dataset kings = LoadDataset(SharedData() / "cambridge-labels" / "KingsCollege", Split::kTrain,
                                    DatasetFormat::kCambridge, labels_only);
  EXPECT_FALSE(kings.frames[0].camera.has_value());
  EXPECT_EQ(kings.intrinsics_from, "");
  labels_only.camera = Pinhole(1670, 1670, 959.5, 539.5);
  const Dataset given = LoadDataset(SharedData() / "cambridge-labels" / "KingsCollege", Split::kTrain,
                                    DatasetFormat::kCambridge, labels_only);
  ASSERT_TRUE(given.frames[0].camera.has_value());
  EXPECT_EQ(given.frames[0].camera->fx, 1670);
}

TEST(ViewSynthesisTest, IntrinsicsFollowAResizedImage) {
  const CameraIntrinsics half = ForImageSize(SevenScenesCamera(), 320, 240);
  EXPECT_DOUBLE_EQ(half.fx, 292.5);
  EXPECT_DOUBLE_EQ(half.cx, 159.75);  // pixel centres at integers: (320 + 0.5) / 2 - 0.5
  EXPECT_THROW(ForImageSize(SevenScenesCamera(), 320, 320), std::runtime_error);
}

TEST(ViewSynthesisTest, DepthPngIsMillimetresWithNoneAsZero) {
  const ScratchDir scratch;
  const fs::path dir = scratch.path();
  cv::Mat raw(2, 3, CV_16U);
  raw.at<uint16_t>(0, 0) = 0;
  raw.at<uint16_t>(0, 1) = 65535;
  raw.at<uint16_t>(0, 2) = 1500;
  raw.at<uint16_t>(1, 0) = 1;
  raw.at<uint16_t>(1, 1) = 65534;
  raw.at<uint16_t>(1, 2) = 4000;
  ASSERT_TRUE(cv::imwrite((dir / "d.depth.png").string(), raw));
  const cv::Mat depth = ReadDepthPng(dir / "d.depth.png");
  EXPECT_EQ(depth.at<float>(0, 0), 0.0f);
  EXPECT_EQ(depth.at<float>(0, 1), 0.0f);
  EXPECT_FLOAT_EQ(depth.at<float>(0, 2), 1.5f);
  EXPECT_FLOAT_EQ(depth.at<float>(1, 0), 0.001f);
  EXPECT_FLOAT_EQ(depth.at<float>(1, 1), 65.534f);
  ASSERT_TRUE(cv::imwrite((dir / "colour.png").string(), cv::Mat(2, 3, CV_8UC3, cv::Scalar::all(9))));
  EXPECT_THROW(ReadDepthPng(dir / "colour.png"), std::runtime_error);
  EXPECT_THROW(ReadDepthPng(dir / "missing.png"), std::runtime_error);
}

// A roll through the homography is the paper's roll augmentation (warpAffine about the image
// centre, which is 7-Scenes' principal point).
TEST(ViewSynthesisTest, RolledHomographyIsTheRollAugmentation) {
  const FrameRecord& frame = RedKitchenTrain().frames[100];
  const cv::Mat image = Image(frame);
  for (const double theta : {15.0, -8.0}) {
    const cv::Mat turned =
        RotateView(image, *frame.camera, geometry::CameraRotation(0, 0, theta * kDeg), UnknownFill::kBlack);
    cv::Mat rolled;
    cv::warpAffine(image, rolled, cv::getRotationMatrix2D(cv::Point2f(320, 240), theta, 1.0), image.size(),
                   cv::INTER_LINEAR, cv::BORDER_CONSTANT, cv::Scalar::all(0));
    cv::Mat inside = cv::Mat::zeros(image.size(), CV_8U);
    cv::circle(inside, cv::Point(320, 240), 230, 255, cv::FILLED);
    const double same = MeanAbsDifference(turned, rolled, inside);
    cv::Mat opposite;
    cv::warpAffine(image, opposite, cv::getRotationMatrix2D(cv::Point2f(320, 240), -theta, 1.0), image.size());
    std::printf("roll %+.0f deg: homography vs warpAffine %.3f grey levels (opposite roll %.3f)\n", theta, same,
                MeanAbsDifference(turned, opposite, inside));
    EXPECT_LT(same, 0.6);
    EXPECT_GT(MeanAbsDifference(turned, opposite, inside), 10 * same + 5);
  }
}

// Each fill rule: black, the border repeated, the image's mean.
TEST(ViewSynthesisTest, TurnedViewFillsWhatItNeverSaw) {
  const FrameRecord& frame = RedKitchenTrain().frames[30];
  const cv::Mat image = Image(frame);
  const Eigen::Matrix3d pan = geometry::CameraRotation(20 * kDeg, 0, 0);
  const cv::Vec3b black = RotateView(image, *frame.camera, pan, UnknownFill::kBlack).at<cv::Vec3b>(240, 639);
  EXPECT_EQ(black, cv::Vec3b(0, 0, 0)) << "panned right: the right edge was never seen";
  const cv::Scalar mean = cv::mean(image);
  const cv::Vec3b filled = RotateView(image, *frame.camera, pan, UnknownFill::kMean).at<cv::Vec3b>(240, 639);
  for (int c = 0; c < 3; ++c) EXPECT_NEAR(filled[c], mean[c], 1.0);
  const cv::Mat border = RotateView(image, *frame.camera, pan, UnknownFill::kBorder);
  EXPECT_NE(border.at<cv::Vec3b>(240, 639), cv::Vec3b(0, 0, 0));
}

TEST(ViewSynthesisTest, IdentityWarpReturnsTheInput) {
  const FrameRecord& frame = RedKitchenTrain().frames[200];
  const cv::Mat image = Image(frame);
  const cv::Mat depth = ReadDepthPng(frame.depth);
  const ViewWarp warp = WarpToPose(image, depth, *frame.camera, frame.pose, frame.pose, UnknownFill::kBlack);
  const cv::Mat with_depth = depth > 0;
  EXPECT_EQ(warp.landed, cv::countNonZero(with_depth));
  EXPECT_EQ(cv::countNonZero(warp.known == 255), cv::countNonZero(with_depth));
  cv::Mat landed_elsewhere;
  cv::bitwise_xor(warp.known == 255, with_depth, landed_elsewhere);
  EXPECT_EQ(cv::countNonZero(landed_elsewhere), 0);
  EXPECT_EQ(MeanAbsDifference(warp.image, image, with_depth), 0.0) << "every pixel with depth stays where it was";
  EXPECT_GT(warp.landed, 600 * 480 / 2) << "most of a Kinect frame has depth";
}

// Frame t seen from the pose of frame t + k: much closer to the real frame t + k than frame t
// itself, over the pixels the warp knows.
TEST(ViewSynthesisTest, DepthWarpPredictsTheLaterFrame) {
  const Dataset& dataset = RedKitchenTrain();
  for (const int k : {5, 10, 20}) {
    double warped_sum = 0, unwarped_sum = 0, known_sum = 0;
    int pairs = 0;
    for (size_t t = 0; t + size_t(k) < dataset.frames.size(); t += 35) {
      const FrameRecord& from = dataset.frames[t];
      const FrameRecord& to = dataset.frames[t + size_t(k)];
      const cv::Mat source = Image(from);
      const cv::Mat target = Image(to);
      const ViewWarp warp =
          WarpToPose(source, ReadDepthPng(from.depth), *from.camera, from.pose, to.pose, UnknownFill::kBlack);
      const cv::Mat known = warp.known > 0;
      warped_sum += MeanAbsDifference(warp.image, target, known);
      unwarped_sum += MeanAbsDifference(source, target, known);
      known_sum += double(cv::countNonZero(known)) / double(known.total());
      ++pairs;
    }
    const double warped = warped_sum / pairs, unwarped = unwarped_sum / pairs;
    std::printf(
        "frame t warped to the pose of t + %d (%d pairs, %.0f%% of pixels known): mean |warped - real| %.2f grey "
        "levels, |unwarped - real| %.2f\n",
        k, pairs, 100 * known_sum / pairs, warped, unwarped);
    EXPECT_LT(warped, 0.6 * unwarped) << "k = " << k;
    EXPECT_GT(known_sum / pairs, 0.5);
  }
}

// A loader sample's label is the camera its image shows: the turned and the moved camera.
TEST(ViewSynthesisTest, LoaderLabelsTurnedAndMovedViews) {
  Dataset dataset = RedKitchenTrain();
  dataset.frames.resize(12);
  const std::vector<Window> windows = MakeSequences(dataset, 3, 3);  // 4 windows
  LoaderOptions options;
  options.batch_size = 64;
  options.shuffle = false;
  options.seed = 3;
  options.workers = 0;
  options.augment_rotation_deg = 10;
  options.augment_pan_deg = 15;
  options.augment_tilt_deg = 5;
  options.augment_views = 2;
  options.view_translation_m = 0.3;
  options.view_rotation_deg = 8;
  options.input.width = 64;
  options.input.height = 48;
  BatchLoader loader(dataset, windows, options);
  ASSERT_EQ(loader.SamplesPerEpoch(), 4 * (1 + 1 + 2));
  Batch batch;
  loader.StartEpoch(0);
  ASSERT_TRUE(loader.Next(&batch));
  ASSERT_EQ(batch.batch, 16);
  const size_t frame_values = size_t(batch.width) * size_t(batch.height) * size_t(batch.channels);
  int turned = 0, moved = 0;
  for (size_t k = 0; k < batch.frames.size(); ++k) {
    const FrameRef& ref = batch.frames[k];
    const FrameRecord& frame = dataset.frames[ref.frame_index];
    const geometry::CameraPose label{
        Eigen::Vector3d(batch.positions[k * 3], batch.positions[k * 3 + 1], batch.positions[k * 3 + 2]),
        Eigen::Quaterniond(batch.orientations[k * 4], batch.orientations[k * 4 + 1], batch.orientations[k * 4 + 2],
                           batch.orientations[k * 4 + 3])};
    cv::Mat expected_view;
    if (ref.view >= 0) {
      ++moved;
      const double distance = geometry::PositionError(label, frame.pose);
      EXPECT_GT(distance, 0.0);
      EXPECT_LE(distance, 0.3 + 1e-6);
      expected_view =
          WarpToPose(Image(frame), ReadDepthPng(frame.depth), *frame.camera, frame.pose, label, UnknownFill::kBlack)
              .image;
    } else if (ref.pan_deg != 0) {
      ++turned;
      EXPECT_LE(std::abs(ref.pan_deg), 15);
      EXPECT_LE(std::abs(ref.tilt_deg), 5);
      const geometry::CameraPose expected = geometry::MoveCamera(
          frame.pose, geometry::CameraRotation(ref.pan_deg * kDeg, ref.tilt_deg * kDeg, ref.rotation_deg * kDeg));
      EXPECT_LT(geometry::OrientationErrorDeg(label.orientation, expected.orientation), 1e-3);
      EXPECT_LT(geometry::PositionError(label, frame.pose), 1e-6) << "a turn keeps the centre";
      expected_view =
          RotateView(Image(frame), *frame.camera,
                     geometry::CameraRotation(ref.pan_deg * kDeg, ref.tilt_deg * kDeg, ref.rotation_deg * kDeg),
                     UnknownFill::kBlack);
    } else {
      continue;
    }
    std::vector<int8_t> expected(frame_values);
    ASSERT_TRUE(Preprocess(BgrFrame(expected_view), MakeInputTransform(options.input), CropOffset{}, expected.data(),
                           expected.size())
                    .ok());
    const std::vector<int8_t> got(batch.images.begin() + long(k * frame_values),
                                  batch.images.begin() + long((k + 1) * frame_values));
    // The label travels as float: a moved view rebuilt from it may land a few pixels on their
    // neighbour.
    size_t off = 0;
    for (size_t i = 0; i < got.size(); ++i) off += std::abs(int(got[i]) - int(expected[i])) > 1 ? 1 : 0;
    EXPECT_LE(off, ref.view >= 0 ? got.size() / 200 : 0) << "frame " << k << ": the loader's view differs";
  }
  EXPECT_EQ(turned, 4 * 3);
  EXPECT_EQ(moved, 8 * 3);
}

TEST(ViewSynthesisTest, LoaderRefusesViewsOfFramesWithoutDepthOrIntrinsics) {
  Dataset dataset = RedKitchenTrain();
  dataset.frames.resize(6);
  dataset.frames[4].depth.clear();
  const std::vector<Window> windows = MakeSequences(dataset, 1, 1);
  LoaderOptions options;
  options.augment_views = 1;
  options.view_translation_m = 0.1;
  try {
    BatchLoader loader(dataset, windows, options);
    FAIL() << "a frame without depth was accepted";
  } catch (const std::invalid_argument& error) {
    EXPECT_NE(std::string(error.what()).find("frame-000004.color.jpg: no depth image"), std::string::npos)
        << error.what();
  }
  dataset.frames[2].camera.reset();
  options.augment_views = 0;
  options.augment_pan_deg = 5;
  try {
    BatchLoader loader(dataset, windows, options);
    FAIL() << "a frame without intrinsics was accepted";
  } catch (const std::invalid_argument& error) {
    EXPECT_NE(std::string(error.what()).find("frame-000002.color.jpg: no intrinsics"), std::string::npos)
        << error.what();
  }
  options.augment_pan_deg = 0;
  options.augment_rotation_deg = 20;  // a roll needs neither
  EXPECT_NO_THROW(BatchLoader(dataset, windows, options));
}

}  // namespace
}  // namespace kestrel::data
