// `kestrel import video`'s library: a video written here with OpenCV's VideoWriter from 20
// redkitchen frames, and CSV pose logs at the frames' timestamps (quaternions, ENU), at half the
// rate (interpolated in between), and as yaw/pitch/roll in NED with a camera-to-body extrinsic,
// import to the expected frames and poses; frames outside the log are refused.
#include "trainer/import/video_import.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>
#include <fstream>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/videoio.hpp>
#include <string>
#include <vector>

#include "tests/trainer/import_test_support.h"
#include "tests/trainer/test_data.h"
#include "trainer/data/dataset.h"

namespace kestrel::import {
namespace {

namespace fs = std::filesystem;
using kestrel::testing::QuaternionDiff;
using kestrel::testing::ScratchDir;
using kestrel::testing::SharedData;

constexpr int kFrames = 20;
constexpr double kFps = 30.0;

std::vector<data::FrameRecord> KitchenFrames() {
  std::vector<data::FrameRecord> frames =
      data::LoadDataset(SharedData() / "7scenes-redkitchen", data::Split::kTrain, data::DatasetFormat::kSevenScenes)
          .frames;
  frames.resize(kFrames);
  return frames;
}

fs::path WriteVideo(const ScratchDir& dir, const std::vector<data::FrameRecord>& frames) {
  const fs::path video = dir.path() / "flight.avi";
  cv::VideoWriter writer(video.string(), cv::CAP_OPENCV_MJPEG, cv::VideoWriter::fourcc('M', 'J', 'P', 'G'), kFps,
                         cv::Size(640, 480));
  EXPECT_TRUE(writer.isOpened());
  for (const data::FrameRecord& frame : frames) writer.write(cv::imread(frame.image.string(), cv::IMREAD_COLOR));
  writer.release();
  return video;
}

std::string Number(double v) {
  char text[32];
  std::snprintf(text, sizeof(text), "%.17g", v);
  return text;
}

// time,x,y,z,qw,qx,qy,qz at t = i / fps for the frames i that `keep` says.
fs::path WriteQuaternionLog(const ScratchDir& dir, const std::string& name,
                            const std::vector<data::FrameRecord>& frames, int every) {
  const fs::path file = dir.path() / name;
  std::ofstream out(file);
  out << "# a motion-capture export\ntime, x, y, z, qw, qx, qy, qz\n";
  for (size_t i = 0; i < frames.size(); i += size_t(every)) {
    const geometry::CameraPose& p = frames[i].pose;
    out << Number(double(i) / kFps);
    for (const double v : {p.position.x(), p.position.y(), p.position.z(), p.orientation.w(), p.orientation.x(),
                           p.orientation.y(), p.orientation.z()}) {
      out << ", " << Number(v);
    }
    out << '\n';
  }
  return file;
}

VideoImportOptions Options(const fs::path& video, const fs::path& poses, const fs::path& out) {
  VideoImportOptions options;
  options.video = video;
  options.poses = poses;
  options.out = out;
  options.progress = false;
  return options;
}

double MeanAbsDiff(const cv::Mat& a, const cv::Mat& b) {
  cv::Mat diff;
  cv::absdiff(a, b, diff);
  return cv::mean(cv::mean(diff))[0];
}

// Imported frames from a log with a row every `every` frames: on a row the pose itself, in
// between the linear / slerp interpolation of the two rows around it (fraction k / every), and
// that within max_m / max_deg of the real pose (printed: the interpolation error).
void ExpectInterpolated(const std::vector<data::FrameRecord>& truth, const std::vector<data::FrameRecord>& got,
                        int every, double max_m, double max_deg) {
  ASSERT_EQ(got.size(), size_t(kFrames - 1));  // the last frame lies after the last row
  double worst_m = 0, worst_deg = 0;
  for (size_t i = 0; i < got.size(); ++i) {
    const size_t k = i % size_t(every);
    if (k == 0) {
      EXPECT_LT(geometry::PositionError(got[i].pose, truth[i].pose), 1e-9) << i;
      continue;
    }
    const geometry::CameraPose& a = truth[i - k].pose;
    const geometry::CameraPose& b = truth[i - k + size_t(every)].pose;
    const double f = double(k) / every;
    EXPECT_LT((got[i].pose.position - ((1 - f) * a.position + f * b.position)).norm(), 1e-9) << i;
    EXPECT_LT(QuaternionDiff(got[i].pose.orientation, a.orientation.slerp(f, b.orientation)), 1e-9) << i;
    worst_m = std::max(worst_m, geometry::PositionError(got[i].pose, truth[i].pose));
    worst_deg = std::max(worst_deg, geometry::OrientationErrorDeg(got[i].pose.orientation, truth[i].pose.orientation));
  }
  std::printf("interpolation error at the in-between frames of a %.0f Hz log: max %.2f mm, %.3f deg\n", kFps / every,
              worst_m * 1e3, worst_deg);
  EXPECT_LT(worst_m, max_m);
  EXPECT_LT(worst_deg, max_deg);
}

TEST(VideoImport, FramesAndPosesAtTheFrameTimestamps) {
  ScratchDir dir;
  const std::vector<data::FrameRecord> truth = KitchenFrames();
  const fs::path video = WriteVideo(dir, truth);
  VideoImportOptions options = Options(video, WriteQuaternionLog(dir, "poses.csv", truth, 1), dir.path() / "out");
  options.split.test_every = 5;
  options.intrinsics = std::array<double, 4>{585, 585, 320, 240};
  const VideoImportReport report = ImportVideo(options);
  EXPECT_EQ(report.video_frames, kFrames);
  EXPECT_EQ(report.kept_frames, kFrames);
  EXPECT_EQ(report.fps, kFps);
  EXPECT_EQ(report.written.train_frames, 16);
  EXPECT_EQ(report.written.test_frames, 4);  // frames 0, 5, 10, 15

  data::Dataset all = data::LoadDataset(options.out, data::Split::kAll);
  ASSERT_EQ(all.frames.size(), size_t(kFrames));
  cv::VideoCapture decoded(video.string());
  for (int i = 0; i < kFrames; ++i) {
    const data::FrameRecord& got = all.frames[size_t(i)];
    EXPECT_EQ(got.frame_number, i);
    EXPECT_LT(geometry::PositionError(got.pose, truth[size_t(i)].pose), 1e-9) << i;
    EXPECT_LT(QuaternionDiff(got.pose.orientation, truth[size_t(i)].pose.orientation), 1e-9) << i;
    // The frame is the video's decoded frame, bit for bit, and that is the original up to MJPEG.
    cv::Mat expected;
    ASSERT_TRUE(decoded.read(expected));
    const cv::Mat image = cv::imread(got.image.string(), cv::IMREAD_COLOR);
    EXPECT_EQ(MeanAbsDiff(image, expected), 0.0) << i;
    EXPECT_LT(MeanAbsDiff(image, cv::imread(truth[size_t(i)].image.string(), cv::IMREAD_COLOR)), 4.0) << i;
  }
  const data::CameraTable cameras = data::ReadCameraTable(options.out);
  ASSERT_NE(cameras.Find(options.out, all.frames[3].image), nullptr);
  EXPECT_EQ(cameras.Find(options.out, all.frames[3].image)->width, 640);

  options.frame_step = 4;
  options.split = SplitOptions{};
  EXPECT_EQ(ImportVideo(options).written.train_frames, 5);  // frames 0, 4, ..., 16
}

TEST(VideoImport, HalfRateLogIsInterpolatedAndNeverExtrapolated) {
  ScratchDir dir;
  const std::vector<data::FrameRecord> truth = KitchenFrames();
  // Rows at 15 Hz: frames 0, 2, ..., 18. Frame 19 lies after the last row.
  VideoImportOptions options =
      Options(WriteVideo(dir, truth), WriteQuaternionLog(dir, "poses15.csv", truth, 2), dir.path() / "out");
  std::string error;
  try {
    ImportVideo(options);
  } catch (const std::runtime_error& e) {
    error = e.what();
  }
  EXPECT_NE(error.find("frame 19 at log time 0.633333 s is outside the pose log (0.000000 to 0.600000 s)"),
            std::string::npos)
      << error;
  EXPECT_NE(error.find("1 bad row"), std::string::npos) << error;
  EXPECT_FALSE(fs::exists(options.out / "frames")) << "nothing is written when a frame is refused";

  options.skip_bad = true;
  const VideoImportReport report = ImportVideo(options);
  EXPECT_EQ(report.bad.items().size(), 1u);
  ExpectInterpolated(truth, data::LoadDataset(options.out, data::Split::kTrain).frames, 2, 0.005, 0.5);
}

TEST(VideoImport, TenHertzLogIsInterpolatedAtThirds) {
  ScratchDir dir;
  const std::vector<data::FrameRecord> truth = KitchenFrames();
  // Rows at frames 0, 3, ..., 18: frames 1, 2, 4, ... lie a third and two thirds of the way.
  VideoImportOptions options =
      Options(WriteVideo(dir, truth), WriteQuaternionLog(dir, "poses10.csv", truth, 3), dir.path() / "out");
  options.skip_bad = true;  // frame 19
  ImportVideo(options);
  ExpectInterpolated(truth, data::LoadDataset(options.out, data::Split::kTrain).frames, 3, 0.01, 1.0);
}

TEST(VideoImport, EulerAnglesInNedWithACameraToBodyExtrinsic) {
  ScratchDir dir;
  const std::vector<data::FrameRecord> truth = KitchenFrames();
  // A forward-looking camera on an FRD body: camera x (right) = body y, y (down) = body z,
  // z (forward) = body x; 10 cm ahead of the body's origin, 5 cm below.
  Eigen::Matrix3d camera_axes;
  camera_axes << 0, 0, 1, 1, 0, 0, 0, 1, 0;
  const Eigen::Quaterniond r_bc(camera_axes);
  EXPECT_LT(QuaternionDiff(r_bc, Eigen::Quaterniond(0.5, 0.5, 0.5, 0.5)), 1e-12);  // as docs/datasets.md says
  const Eigen::Vector3d t_bc(0.10, 0, 0.05);
  Eigen::Matrix3d enu_from_ned;
  enu_from_ned << 0, 1, 0, 1, 0, 0, 0, 0, -1;
  const fs::path log = dir.path() / "ned.csv";
  std::ofstream out(log);
  out << "t_ms,north,east,down,yaw_deg,pitch_deg,roll_deg,battery\n";
  for (size_t i = 0; i < truth.size(); ++i) {
    const Eigen::Matrix3d r_wb_enu = truth[i].pose.orientation.toRotationMatrix() * r_bc.toRotationMatrix().transpose();
    const Eigen::Vector3d p_enu = truth[i].pose.position - r_wb_enu * t_bc;
    const Eigen::Matrix3d r_wb_ned = enu_from_ned.transpose() * r_wb_enu;
    const Eigen::Vector3d p_ned = enu_from_ned.transpose() * p_enu;
    const Eigen::Vector3d ypr = r_wb_ned.eulerAngles(2, 1, 0) * 180.0 / M_PI;
    out << Number(1000.0 * double(i) / kFps);
    for (const double v : {p_ned.x(), p_ned.y(), p_ned.z(), ypr[0], ypr[1], ypr[2], 12.1}) out << "," << Number(v);
    out << '\n';
  }
  out.close();
  VideoImportOptions options = Options(WriteVideo(dir, truth), log, dir.path() / "out");
  options.log.time_column = "t_ms";
  options.log.time_scale = 1e-3;
  options.log.position_columns = {"north", "east", "down"};
  options.log.euler_columns = std::array<std::string, 3>{"yaw_deg", "pitch_deg", "roll_deg"};
  options.log.euler_axes = "zyx";
  options.log.world = WorldFrame::kNed;
  options.log.camera_to_body = r_bc;
  options.log.camera_in_body = t_bc;
  ImportVideo(options);
  const std::vector<data::FrameRecord> got = data::LoadDataset(options.out, data::Split::kTrain).frames;
  ASSERT_EQ(got.size(), truth.size());
  for (size_t i = 0; i < got.size(); ++i) {
    EXPECT_LT(geometry::PositionError(got[i].pose, truth[i].pose), 1e-9) << i;
    EXPECT_LT(QuaternionDiff(got[i].pose.orientation, truth[i].pose.orientation), 1e-9) << i;
  }

  // A header without the named column, and a row that does not parse, are named.
  std::ofstream(dir.path() / "bad.csv") << "t_ms,north,east,down,yaw_deg,pitch_deg,roll_deg\n0,1,2,3,4,5,6\n"
                                           "33,1,2,3,4,five,6\n66,1,2,3,4,5,6\n";
  options.poses = dir.path() / "bad.csv";
  options.skip_bad = true;
  BadRows bad;
  PoseLog::Read(options.poses, options.log, &bad);
  ASSERT_EQ(bad.items().size(), 1u);
  EXPECT_NE(bad.items()[0].message.find("bad.csv:3: column 'pitch_deg': 'five' is not a finite number"),
            std::string::npos)
      << bad.items()[0].message;
  options.log.time_column = "time";
  EXPECT_THROW(PoseLog::Read(options.poses, options.log, &bad), std::runtime_error);
}

}  // namespace
}  // namespace kestrel::import
