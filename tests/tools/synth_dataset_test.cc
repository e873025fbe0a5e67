// `kestrel synth` end to end at a tiny size: determinism (same seed, same bytes; thread count
// irrelevant), the written labels and pose files against the planned poses (parsed here with
// separate code), the raw frame stream read back byte by byte, the flights' geometry, the
// keep-out around flights and real trajectories placed over the city, the depth files and the
// extra training views.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include "tools/synth/city.h"
#include "tools/synth/extra_views.h"
#include "tools/synth/flight.h"
#include "tools/synth/synth.h"
#include "tools/synth/trajectory.h"
#include "trainer/geometry/pose.h"

namespace kestrel::synth {
namespace {

namespace fs = std::filesystem;
using Eigen::Vector3d;

constexpr double kDeg = M_PI / 180.0;

// An empty scratch directory, removed with everything in it when the test ends.
class ScratchDirectory {
 public:
  explicit ScratchDirectory(const std::string& name)
      : path_(fs::temp_directory_path() / ("kestrel-synth-test-" + std::to_string(getpid())) / name) {
    fs::remove_all(path_);
    fs::create_directories(path_);
  }
  ~ScratchDirectory() { fs::remove_all(path_.parent_path()); }
  const fs::path& path() const { return path_; }

 private:
  fs::path path_;
};

std::string ReadBytes(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

std::vector<std::string> Lines(const fs::path& path) {
  std::ifstream in(path);
  std::vector<std::string> lines;
  for (std::string line; std::getline(in, line);) lines.push_back(line);
  return lines;
}

std::set<std::string> FilesUnder(const fs::path& root) {
  std::set<std::string> files;
  for (const auto& entry : fs::recursive_directory_iterator(root)) {
    if (entry.is_regular_file()) files.insert(fs::relative(entry.path(), root).string());
  }
  return files;
}

// A dataset small enough to render in about a second.
SynthOptions TinyOptions(const fs::path& out, DatasetFormat format) {
  SynthOptions o;
  o.out = out;
  o.format = format;
  o.width = 64;
  o.height = 48;
  o.max_frames = 6;
  o.render.threads = 2;
  return o;
}

void ExpectSamePose(const geometry::CameraPose& written, const geometry::CameraPose& planned,
                    const std::string& where) {
  EXPECT_LT(geometry::PositionError(written, planned), 2e-6) << where;
  EXPECT_LT(geometry::OrientationErrorDeg(written.orientation, planned.orientation), 1e-5) << where;
}

TEST(SynthDataset, SameSeedGivesTheSameBytesWhateverTheThreadCount) {
  const ScratchDirectory scratch_a("same-a"), scratch_b("same-b"), scratch_c("other-seed");
  const fs::path &a = scratch_a.path(), &b = scratch_b.path(), &c = scratch_c.path();
  SynthOptions o = TinyOptions(a, DatasetFormat::kCambridge);
  o.stream = a / "test.kstream";
  o.render.threads = 1;
  RunSynth(o);
  o.out = b;
  o.stream = b / "test.kstream";
  o.render.threads = 3;
  RunSynth(o);
  const std::set<std::string> files = FilesUnder(a);
  ASSERT_EQ(files, FilesUnder(b));
  ASSERT_GE(files.size(), 12u + 5u);  // 6 + 6 frames, two label files, intrinsics, synth.json, the stream
  for (const std::string& file : files) EXPECT_EQ(ReadBytes(a / file), ReadBytes(b / file)) << file;

  o.out = c;
  o.stream.clear();
  o.seed = 2;
  RunSynth(o);
  EXPECT_NE(ReadBytes(a / "seq1/frame00001.png"), ReadBytes(c / "seq1/frame00001.png"));
  EXPECT_NE(ReadBytes(a / "dataset_train.txt"), ReadBytes(c / "dataset_train.txt"));
  EXPECT_NE(ReadBytes(a / "seq3/frame00006.png"), ReadBytes(c / "seq3/frame00006.png"));
}

TEST(SynthDataset, CambridgeLabelsHoldThePlannedPoses) {
  const ScratchDirectory scratch("cambridge");
  const fs::path& dir = scratch.path();
  const SynthOptions o = TinyOptions(dir, DatasetFormat::kCambridge);
  const SynthSummary summary = RunSynth(o);
  const std::vector<PlannedSequence> plan = PlanFlights(o);
  EXPECT_EQ(summary.train_frames, 6);
  EXPECT_EQ(summary.test_frames, 6);
  std::vector<std::string> lines[2] = {Lines(dir / "dataset_train.txt"), Lines(dir / "dataset_test.txt")};
  for (const auto& l : lines) {
    ASSERT_GE(l.size(), 3u);
    EXPECT_EQ(l[0], "Visual Landmark Dataset V1");
    EXPECT_EQ(l[1], "ImageFile, Camera Position [X Y Z W P Q R]");
    EXPECT_EQ(l[2], "");
  }
  size_t next[2] = {3, 3};
  for (size_t s = 0; s < plan.size(); ++s) {
    std::vector<std::string>& split = lines[plan[s].train ? 0 : 1];
    for (size_t f = 0; f < plan[s].frames.size(); ++f) {
      const std::string where = "sequence " + std::to_string(s + 1) + " frame " + std::to_string(f);
      ASSERT_LT(next[plan[s].train ? 0 : 1], split.size()) << where;
      const std::string& line = split[next[plan[s].train ? 0 : 1]++];
      char name[64];
      double x, y, z, w, p, q, r;
      ASSERT_EQ(std::sscanf(line.c_str(), "%63s %lf %lf %lf %lf %lf %lf %lf", name, &x, &y, &z, &w, &p, &q, &r), 8)
          << line;
      char expected_name[64];
      std::snprintf(expected_name, sizeof(expected_name), "seq%zu/frame%05zu.png", s + 1, f + 1);
      EXPECT_STREQ(name, expected_name);
      ExpectSamePose(geometry::PoseFromCambridge(Vector3d(x, y, z), Eigen::Quaterniond(w, p, q, r)),
                     plan[s].frames[f].pose, where);
      const cv::Mat image = cv::imread((dir / name).string(), cv::IMREAD_UNCHANGED);
      ASSERT_FALSE(image.empty()) << name;
      EXPECT_EQ(image.cols, 64);
      EXPECT_EQ(image.rows, 48);
      EXPECT_EQ(image.type(), CV_8UC3);
    }
  }
  EXPECT_EQ(next[0], lines[0].size());
  EXPECT_EQ(next[1], lines[1].size());
}

TEST(SynthDataset, SevenScenesFilesHoldThePlannedPoses) {
  const ScratchDirectory scratch("7scenes");
  const fs::path& dir = scratch.path();
  const SynthOptions o = TinyOptions(dir, DatasetFormat::kSevenScenes);
  const SynthSummary summary = RunSynth(o);
  const std::vector<PlannedSequence> plan = PlanFlights(o);
  EXPECT_EQ(Lines(dir / "TrainSplit.txt"), (std::vector<std::string>{"sequence1", "sequence2"}));
  EXPECT_EQ(Lines(dir / "TestSplit.txt"), (std::vector<std::string>{"sequence3"}));
  std::ifstream intrinsics(dir / "camera-intrinsics.txt");
  double k[9];
  for (double& v : k) ASSERT_TRUE(intrinsics >> v);
  EXPECT_EQ(k[0], summary.camera.fx);
  EXPECT_EQ(k[2], summary.camera.cx);
  EXPECT_EQ(k[4], summary.camera.fy);
  EXPECT_EQ(k[5], summary.camera.cy);
  EXPECT_EQ(k[8], 1.0);
  EXPECT_DOUBLE_EQ(summary.camera.fx, 585.0 * 64 / 640);
  for (size_t s = 0; s < plan.size(); ++s) {
    for (size_t f = 0; f < plan[s].frames.size(); ++f) {
      char stem[64];
      std::snprintf(stem, sizeof(stem), "seq-%02zu/frame-%06zu", s + 1, f);
      std::ifstream pose_file(dir / (std::string(stem) + ".pose.txt"));
      Eigen::Matrix4d t;
      for (int i = 0; i < 16; ++i) ASSERT_TRUE(pose_file >> t(i / 4, i % 4)) << stem;
      EXPECT_TRUE(t.row(3).isApprox(Eigen::RowVector4d(0, 0, 0, 1))) << stem;
      ExpectSamePose(geometry::PoseFromCameraToWorld(t), plan[s].frames[f].pose, stem);
      EXPECT_TRUE(fs::exists(dir / (std::string(stem) + ".color.png"))) << stem;
    }
  }
}

// Reads little-endian fields from the stream's bytes, independently of the writer's code.
struct LittleEndian {
  const std::string& bytes;
  size_t at;
  uint64_t Unsigned(int size) {
    uint64_t v = 0;
    for (int i = 0; i < size; ++i) v |= static_cast<uint64_t>(static_cast<uint8_t>(bytes.at(at + i))) << (8 * i);
    at += size;
    return v;
  }
  double Double() {
    const uint64_t bits = Unsigned(8);
    double v;
    std::memcpy(&v, &bits, 8);
    return v;
  }
};

TEST(SynthDataset, FrameStreamHoldsTheTestFlightAsDocumented) {
  const ScratchDirectory scratch("stream");
  const fs::path& dir = scratch.path();
  SynthOptions o = TinyOptions(dir, DatasetFormat::kCambridge);
  o.width = 70;  // 210 bytes a row, padded to 224
  o.test_paths = {PathType::kLanes, PathType::kOrbit};
  o.stream = dir / "flight.kstream";
  const SynthSummary summary = RunSynth(o);
  const std::vector<PlannedSequence> plan = PlanFlights(o);
  const std::string bytes = ReadBytes(o.stream);
  LittleEndian in{bytes, 0};
  ASSERT_EQ(bytes.substr(0, 8), std::string("KSTREAM\0", 8));
  in.at = 8;
  EXPECT_EQ(in.Unsigned(4), 1u);   // version
  EXPECT_EQ(in.Unsigned(4), 96u);  // header bytes
  EXPECT_EQ(in.Unsigned(4), 70u);  // width
  EXPECT_EQ(in.Unsigned(4), 48u);  // height
  EXPECT_EQ(in.Unsigned(4), 0u);   // RGB888
  const uint64_t stride = in.Unsigned(4);
  EXPECT_EQ(stride, 224u);
  const uint64_t count = in.Unsigned(4);
  EXPECT_EQ(count, 6u);
  EXPECT_EQ(static_cast<int>(count), summary.test_frames);
  EXPECT_EQ(in.Unsigned(4), 72u);  // record header bytes
  EXPECT_EQ(in.Double(), o.flight.frame_rate);
  EXPECT_EQ(in.Double(), summary.camera.fx);
  EXPECT_EQ(in.Double(), summary.camera.fy);
  EXPECT_EQ(in.Double(), summary.camera.cx);
  EXPECT_EQ(in.Double(), summary.camera.cy);
  for (; in.at < 96; ++in.at) EXPECT_EQ(bytes[in.at], 0) << "reserved byte " << in.at;
  ASSERT_EQ(bytes.size(), 96 + count * (72 + stride * 48));
  EXPECT_EQ(static_cast<int64_t>(bytes.size()), summary.stream_bytes);

  const uint64_t period = static_cast<uint64_t>(std::llround(1e6 / o.flight.frame_rate));
  uint64_t frame = 0;
  for (size_t s = 0; s < plan.size(); ++s) {
    if (plan[s].train) continue;
    for (size_t f = 0; f < plan[s].frames.size(); ++f, ++frame) {
      const std::string where = "stream frame " + std::to_string(frame);
      EXPECT_EQ(in.Unsigned(8), frame * period) << where;  // the sequences follow each other
      EXPECT_EQ(in.Unsigned(4), 1u) << where;              // pose present
      EXPECT_EQ(in.Unsigned(4), stride * 48) << where;
      geometry::CameraPose pose;
      for (int i = 0; i < 3; ++i) pose.position[i] = in.Double();
      const double w = in.Double(), x = in.Double(), y = in.Double(), z = in.Double();
      pose.orientation = Eigen::Quaterniond(w, x, y, z);
      EXPECT_GE(w, 0.0) << where;
      EXPECT_EQ(pose.position, plan[s].frames[f].pose.position) << where;
      EXPECT_LT(geometry::OrientationErrorDeg(pose.orientation, plan[s].frames[f].pose.orientation), 1e-9) << where;
      // The pixels are the test image's, as RGB, rows padded with zeros.
      char name[64];
      std::snprintf(name, sizeof(name), "seq%zu/frame%05zu.png", s + 1, f + 1);
      cv::Mat rgb;
      cv::cvtColor(cv::imread((dir / name).string()), rgb, cv::COLOR_BGR2RGB);
      ASSERT_EQ(rgb.cols, 70) << name;
      for (int r = 0; r < 48; ++r) {
        const std::string row = bytes.substr(in.at + r * stride, stride);
        ASSERT_EQ(std::memcmp(row.data(), rgb.ptr(r), 210), 0) << where << " row " << r;
        ASSERT_EQ(row.substr(210), std::string(14, '\0')) << where << " row " << r << " padding";
      }
      in.at += stride * 48;
    }
  }
  EXPECT_EQ(frame, count);
  EXPECT_EQ(in.at, bytes.size());
}

// The depth files: names beside the images (7-Scenes' own and the Cambridge layout's),
// millimetres rounded, 0 for none and for what 16 bits cannot hold, read back as written.
TEST(SynthDepthFiles, MillimetresRoundTripWithZeroForNone) {
  EXPECT_EQ(DepthPath("seq-01/frame-000000.color.png"), "seq-01/frame-000000.depth.png");
  EXPECT_EQ(DepthPath("seq1/frame00001.png"), "seq1/frame00001.depth.png");
  EXPECT_THROW(DepthPath("seq1/frame00001.jpg"), std::invalid_argument);
  const float nan = std::numeric_limits<float>::quiet_NaN();
  const std::vector<float> metres = {0.0f, 1.2344f, 1.2346f, 30.0f, 65.535f, 65.5356f, 70.0f, -1.0f, nan, 0.0004f};
  const std::vector<int> millimetres = {0, 1234, 1235, 30000, 65535, 0, 0, 0, 0, 0};
  cv::Mat depth(2, static_cast<int>(metres.size()), CV_32F, cv::Scalar(0));
  for (size_t i = 0; i < metres.size(); ++i) depth.at<float>(1, static_cast<int>(i)) = metres[i];
  const cv::Mat mm = DepthMillimetres(depth);
  ASSERT_EQ(mm.type(), CV_16U);
  for (size_t i = 0; i < metres.size(); ++i) {
    EXPECT_EQ(mm.at<uint16_t>(1, static_cast<int>(i)), millimetres[i]) << metres[i] << " m";
    EXPECT_EQ(mm.at<uint16_t>(0, static_cast<int>(i)), 0);
  }
  for (const DatasetFormat format : {DatasetFormat::kSevenScenes, DatasetFormat::kCambridge}) {
    const ScratchDirectory scratch("depth-" + DatasetFormatName(format));
    DatasetWriter writer(format, scratch.path(), PinholeCamera::Centred(depth.cols, depth.rows));
    writer.BeginSequence(true);
    writer.AddFrame(cv::Mat(depth.size(), CV_8UC3, cv::Scalar(1, 2, 3)), geometry::CameraPose{}, &depth);
    writer.Finish();
    const fs::path file = scratch.path() / (format == DatasetFormat::kSevenScenes ? "seq-01/frame-000000.depth.png"
                                                                                  : "seq1/frame00001.depth.png");
    const cv::Mat read = cv::imread(file.string(), cv::IMREAD_UNCHANGED);
    ASSERT_EQ(read.type(), CV_16U) << file;
    EXPECT_EQ(cv::norm(read, mm, cv::NORM_INF), 0.0) << file;
  }
}

// --depth writes one depth image per frame, the images unchanged; what is under the flights is
// at a plausible depth and the sky (the top rows, the camera pitched 15 degrees) has none.
TEST(SynthDepthFiles, EveryFrameGetsItsDepthAndTheImagesStayTheSame) {
  const ScratchDirectory with("with-depth"), without("without-depth");
  SynthOptions o = TinyOptions(without.path(), DatasetFormat::kSevenScenes);
  RunSynth(o);
  o.out = with.path();
  o.depth = true;
  RunSynth(o);
  std::set<std::string> expected = FilesUnder(without.path());
  int depth_files = 0;
  for (const std::string& file : FilesUnder(without.path())) {
    if (file.size() < 10 || file.substr(file.size() - 10) != ".color.png") continue;
    expected.insert(DepthPath(file));
    ++depth_files;
    EXPECT_EQ(ReadBytes(with.path() / file), ReadBytes(without.path() / file)) << file;
    const cv::Mat depth = cv::imread((with.path() / DepthPath(file)).string(), cv::IMREAD_UNCHANGED);
    ASSERT_EQ(depth.type(), CV_16U) << file;
    ASSERT_EQ(depth.size(), cv::Size(64, 48));
    EXPECT_EQ(depth.at<uint16_t>(0, 32), 0) << file << ": the sky";
    // ~37 deg below the horizon from 30-32 m: the ground at ~46 m, or a roof nearer (buildings
    // stay keep_out_margin below the flights).
    const int bottom = depth.at<uint16_t>(47, 32);
    EXPECT_GT(bottom, 4000) << file;
    EXPECT_LT(bottom, 50000) << file;
  }
  EXPECT_EQ(depth_files, 12);
  EXPECT_EQ(FilesUnder(with.path()), expected);
}

// Extra views: in the training split only, after the test sequence (which keeps its number and
// bytes, as does the town), as many as asked in runs, the same bytes for the same seed whatever
// the thread count, other bytes for another seed; synth.json says how many.
TEST(SynthExtraViews, AreTrainingOnlyDeterministicAndLeaveTheRestAsItWas) {
  const ScratchDirectory plain("plain"), scratch_a("extra-a"), scratch_b("extra-b"), scratch_c("extra-seed");
  SynthOptions o = TinyOptions(plain.path(), DatasetFormat::kCambridge);
  RunSynth(o);
  o.extra.views = 7;
  o.extra.run = 3;
  o.out = scratch_a.path();
  const SynthSummary summary = RunSynth(o);
  EXPECT_EQ(summary.extra_frames, 7);
  EXPECT_EQ(summary.extra_sequences, 3);  // 3 + 3 + 1
  EXPECT_EQ(summary.train_frames, 6 + 7);
  EXPECT_EQ(summary.test_frames, 6);
  const fs::path& a = scratch_a.path();
  const std::vector<std::string> test_lines = Lines(a / "dataset_test.txt");
  EXPECT_EQ(test_lines, Lines(plain.path() / "dataset_test.txt"));
  for (size_t i = 3; i < test_lines.size(); ++i) EXPECT_EQ(test_lines[i].rfind("seq3/", 0), 0u) << test_lines[i];
  std::vector<std::string> train_lines = Lines(a / "dataset_train.txt");
  const std::vector<std::string> plain_train = Lines(plain.path() / "dataset_train.txt");
  ASSERT_EQ(train_lines.size(), plain_train.size() + 7);
  EXPECT_TRUE(std::equal(plain_train.begin(), plain_train.end(), train_lines.begin()));
  std::vector<std::string> extra_names;
  for (size_t i = plain_train.size(); i < train_lines.size(); ++i) {
    extra_names.push_back(train_lines[i].substr(0, train_lines[i].find(' ')));
  }
  EXPECT_EQ(extra_names, (std::vector<std::string>{"seq4/frame00001.png", "seq4/frame00002.png", "seq4/frame00003.png",
                                                   "seq5/frame00001.png", "seq5/frame00002.png", "seq5/frame00003.png",
                                                   "seq6/frame00001.png"}));
  for (const std::string& file : FilesUnder(plain.path())) {
    if (file == "synth.json" || file == "dataset_train.txt") continue;  // the train labels: compared above
    EXPECT_EQ(ReadBytes(a / file), ReadBytes(plain.path() / file)) << file << " changed by the extra views";
  }
  std::ifstream description(a / "synth.json");
  const nlohmann::json j = nlohmann::json::parse(description);
  EXPECT_EQ(j.at("extra_views").at("frames"), 7);
  EXPECT_EQ(j.at("extra_views").at("sequences"), 3);
  EXPECT_EQ(j.at("train_frames"), 13);

  o.out = scratch_b.path();
  o.render.threads = 1;
  RunSynth(o);
  const std::set<std::string> files = FilesUnder(a);
  ASSERT_EQ(files, FilesUnder(scratch_b.path()));
  for (const std::string& file : files) EXPECT_EQ(ReadBytes(a / file), ReadBytes(scratch_b.path() / file)) << file;
  o.out = scratch_c.path();
  o.seed = 2;
  RunSynth(o);
  EXPECT_NE(ReadBytes(a / "seq4/frame00001.png"), ReadBytes(scratch_c.path() / "seq4/frame00001.png"));
}

// The pose rule: with no offsets and no attitude ranges a run re-flies consecutive training
// frames exactly (raised by the height offset, level heading kept); with ranges, every view's
// height, pitch and roll lie in them and its centre within the horizontal offsets of a training
// frame; no camera comes near a shape.
TEST(SynthExtraViews, PosesFollowTheFlightsWithinTheRanges) {
  SynthOptions o;
  o.flight.yaw_jitter_deg = o.flight.pitch_jitter_deg = o.flight.roll_jitter_deg = 0.0;
  o.flight.bank = false;
  o.flight.pitch_deg = 15.0;
  std::vector<FlightSequence> training;
  std::vector<Vector3d> keep_out;
  for (const PlannedSequence& p : PlanFlights(o)) {
    for (const FlightFrame& f : p.frames) keep_out.push_back(f.pose.position);
    if (p.train) training.push_back(p.frames);
  }
  const Scene scene = GenerateCity(o.seed, o.city, keep_out);
  ExtraViewOptions exact;
  exact.views = 40;
  exact.run = 4;
  exact.lateral_m = exact.along_m = exact.roll_deg = exact.yaw_deg = 0.0;
  exact.altitude_min_m = exact.altitude_max_m = 3.0;
  exact.pitch_min_deg = exact.pitch_max_deg = 15.0;
  const std::vector<FlightSequence> runs = PlanExtraViews(exact, training, scene, o.city.keep_out_margin, 9);
  ASSERT_EQ(runs.size(), 10u);
  for (const FlightSequence& run : runs) {
    ASSERT_EQ(run.size(), 4u);
    // Find the run's first frame among the flights; the others follow it.
    bool found = false;
    for (const FlightSequence& flight : training) {
      for (size_t i = 0; i + run.size() <= flight.size() && !found; ++i) {
        if ((flight[i].pose.position + Vector3d(0, 0, 3) - run[0].pose.position).norm() > 1e-9) continue;
        found = true;
        for (size_t k = 0; k < run.size(); ++k) {
          geometry::CameraPose raised = flight[i + k].pose;
          raised.position.z() += 3.0;
          ExpectSamePose(run[k].pose, raised, "run frame " + std::to_string(k));
          EXPECT_EQ(run[k].timestamp_us, flight[i + k].timestamp_us - flight[i].timestamp_us);
        }
      }
    }
    EXPECT_TRUE(found) << "a run that re-flies no training stretch";
  }

  const ExtraViewOptions ranges;  // the defaults
  const std::vector<FlightSequence> wide = PlanExtraViews(ranges, training, scene, o.city.keep_out_margin, 9);
  EXPECT_TRUE(wide.empty());  // 0 views by default
  ExtraViewOptions some = ranges;
  some.views = 60;
  some.run = 5;
  int views = 0;
  for (const FlightSequence& run : PlanExtraViews(some, training, scene, o.city.keep_out_margin, 9)) {
    for (const FlightFrame& f : run) {
      ++views;
      const Eigen::Matrix3d r = f.pose.orientation.toRotationMatrix();
      const double pitch = std::asin(-r.col(2).z()) / kDeg;
      const double roll = std::asin(-r.col(0).z() / std::cos(pitch * kDeg)) / kDeg;
      EXPECT_GE(pitch, some.pitch_min_deg - 1e-9);
      EXPECT_LE(pitch, some.pitch_max_deg + 1e-9);
      EXPECT_LE(std::abs(roll), some.roll_deg + 1e-9);
      EXPECT_GE(f.pose.position.z(), o.flight.altitude + some.altitude_min_m - 1e-9);
      EXPECT_LE(f.pose.position.z(), o.flight.altitude + some.altitude_max_m + 1e-9);
      double nearest = 1e9;
      for (const FlightSequence& flight : training) {
        for (const FlightFrame& t : flight) {
          nearest = std::min(nearest, (t.pose.position - f.pose.position).head<2>().norm());
        }
      }
      EXPECT_LE(nearest, std::hypot(some.lateral_m, some.along_m) + 1e-9);
      for (const Shape& shape : scene.shapes()) {
        EXPECT_FALSE(Bounds(shape).Expanded(o.city.keep_out_margin).Contains(f.pose.position.cast<float>()));
      }
    }
  }
  EXPECT_EQ(views, 60);
  ExtraViewOptions inverted = some;
  inverted.altitude_min_m = 5.0;
  inverted.altitude_max_m = 1.0;
  EXPECT_THROW(PlanExtraViews(inverted, training, scene, o.city.keep_out_margin, 9), std::invalid_argument);
}

TEST(SynthFlight, LanesFlyAtTheSpeedFrameRateAndAltitudeWithTheCameraAhead) {
  FlightOptions o;
  const FlightSequence lanes = Fly(PathType::kLanes, o, FlightVariant{});
  ASSERT_GT(lanes.size(), 100u);
  const double spacing = o.speed / o.frame_rate;
  double max_turn_deg = 0.0;
  int straight = 0;
  for (size_t i = 0; i < lanes.size(); ++i) {
    const geometry::CameraPose& p = lanes[i].pose;
    EXPECT_EQ(lanes[i].timestamp_us, std::llround(i * 1e6 / o.frame_rate));
    EXPECT_NEAR(p.position.z(), o.altitude, 1e-9);
    const Eigen::Matrix3d r = p.orientation.toRotationMatrix();
    // Pitch: the optical axis is pitch_deg (+- the jitter) below the horizon.
    EXPECT_NEAR(std::asin(-r.col(2).z()) * 180 / M_PI, o.pitch_deg, o.pitch_jitter_deg + 1e-6);
    if (i == 0) continue;
    const Vector3d step = p.position - lanes[i - 1].pose.position;
    EXPECT_LE(step.norm(), spacing + 1e-6);
    max_turn_deg = std::max(max_turn_deg, geometry::OrientationErrorDeg(p.orientation, lanes[i - 1].pose.orientation));
    if (std::abs(step.y()) < 1e-9) {  // on a lane: full speed, heading along it
      ++straight;
      EXPECT_NEAR(step.norm(), spacing, 1e-6);
      const double heading_error = std::acos(
          std::clamp(step.normalized().dot(r.col(2).normalized()) / std::cos(std::asin(-r.col(2).z())), -1.0, 1.0));
      if (std::abs(p.position.x()) < 70) {
        EXPECT_LT(heading_error * 180 / M_PI, o.yaw_jitter_deg + 0.5);
      }
    }
  }
  EXPECT_GT(straight, 100);
  // Smooth attitude: at 10 m/s and 2 Hz a half-turn of radius 26.7 m takes ~17 frames.
  EXPECT_LT(max_turn_deg, 60.0);
  std::printf("lanes: %zu frames, largest attitude change between frames %.1f deg\n", lanes.size(), max_turn_deg);
}

TEST(SynthFlight, TurnsBankLeftSideDownWhenTurningLeft) {
  FlightOptions o;
  o.roll_jitter_deg = 0.0;
  const FlightSequence lanes = Fly(PathType::kLanes, o, FlightVariant{});
  // Around the first turn (east end, counter-clockwise, radius 160 / 3 / 2 m at 10 m/s):
  // atan(v^2 / (r g)) = atan(100 / (26.67 * 9.81)) = 20.9 degrees.
  double strongest = 0.0;
  for (const FlightFrame& f : lanes) {
    if (f.pose.position.x() > 85 && f.pose.position.y() > -80 && f.pose.position.y() < -80 + 160.0 / 3) {
      const double right_up = f.pose.orientation.toRotationMatrix().col(0).z();  // > 0: left side down
      strongest = std::max(strongest, std::asin(right_up) * 180 / M_PI);
    }
  }
  EXPECT_NEAR(strongest, 20.9, 1.0);
}

TEST(SynthFlight, TestFlightsDifferFromTrainingFlights) {
  SynthOptions o;
  const std::vector<PlannedSequence> plan = PlanFlights(o);
  ASSERT_EQ(plan.size(), 3u);
  EXPECT_TRUE(plan[0].train && plan[1].train && !plan[2].train);
  std::set<long> train_lane_y, test_lane_y;
  for (const FlightFrame& f : plan[0].frames) train_lane_y.insert(std::lround(f.pose.position.y()));
  for (const FlightFrame& f : plan[2].frames) {
    test_lane_y.insert(std::lround(f.pose.position.y()));
    EXPECT_NEAR(f.pose.position.z(), o.flight.altitude + o.test_altitude_offset, 1e-9);
  }
  // Lanes 160 / 3 m apart: training at -80, -26.7, 26.7, 80; testing between them.
  EXPECT_TRUE(train_lane_y.count(-80) && train_lane_y.count(-27) && train_lane_y.count(27) && train_lane_y.count(80));
  EXPECT_TRUE(test_lane_y.count(-53) && test_lane_y.count(0) && test_lane_y.count(53));
  EXPECT_FALSE(test_lane_y.count(-80) || test_lane_y.count(-27) || test_lane_y.count(80));
  // Every path type flies over the city at the configured speed.
  for (const PathType type : {PathType::kOrbit, PathType::kWaypoints, PathType::kCrossLanes}) {
    const FlightSequence flight = Fly(type, o.flight, FlightVariant{});
    ASSERT_GT(flight.size(), 20u) << PathTypeName(type);
    for (size_t i = 1; i < flight.size(); ++i) {
      EXPECT_LE((flight[i].pose.position - flight[i - 1].pose.position).norm(),
                o.flight.speed / o.flight.frame_rate + 1e-6);
      EXPECT_GE(flight[i].pose.position.z(), 5.0);
      // Over the area, the 10 m run-outs and the half-turns between lanes included.
      const double reach = 0.5 * o.flight.area_size + 10.0 + 0.5 * o.flight.area_size / (o.flight.lanes - 1);
      EXPECT_LE(flight[i].pose.position.head<2>().cwiseAbs().maxCoeff(), reach + 1e-6);
    }
  }
}

TEST(SynthCity, NoShapeComesNearAFlight) {
  SynthOptions o;
  o.flight.altitude = 12.0;  // low enough that flights pass between and over buildings
  const std::vector<PlannedSequence> plan = PlanFlights(o);
  std::vector<Vector3d> cameras;
  for (const PlannedSequence& p : plan) {
    for (const FlightFrame& f : p.frames) cameras.push_back(f.pose.position);
  }
  CityStats stats;
  const Scene scene = GenerateCity(o.seed, o.city, cameras, &stats);
  EXPECT_GT(stats.lowered + stats.dropped, 0) << "a 12 m flight must cut through something";
  EXPECT_GT(stats.buildings, 30);
  for (const Shape& shape : scene.shapes()) {
    const Aabb box = Bounds(shape).Expanded(o.city.keep_out_margin - 1e-3f);
    for (const Vector3d& c : cameras) ASSERT_FALSE(box.Contains(c.cast<float>())) << "camera at " << c.transpose();
  }
  std::printf("keep-out at 12 m: %d buildings, %d lowered, %d shapes dropped\n", stats.buildings, stats.lowered,
              stats.dropped);
}

TEST(SynthTrajectory, CambridgeTrajectoryIsPlacedOverTheCityKeepingItsShape) {
  const char* data = std::getenv("KESTREL_SHARED_DATA");
  ASSERT_NE(data, nullptr) << "KESTREL_SHARED_DATA is not set";
  const fs::path file = fs::path(data) / "cambridge-labels/KingsCollege/dataset_train.txt";
  ASSERT_TRUE(fs::exists(file)) << file;
  const std::vector<LabelledPose> poses = ReadCambridgeLabels(file);
  EXPECT_EQ(poses.size(), Lines(file).size() - 3);
  for (size_t i = 1; i < poses.size(); ++i) {
    EXPECT_TRUE(poses[i - 1].sequence < poses[i].sequence ||
                (poses[i - 1].sequence == poses[i].sequence && poses[i - 1].frame < poses[i].frame));
  }
  const double area = 160.0, altitude = 30.0;
  const TrajectoryPlacement placement = PlaceTrajectory(poses, area, altitude);
  const std::vector<FlightSequence> flights = FlyTrajectory(poses, placement, 2.0);
  size_t frames = 0;
  double lowest = 1e300, level = 0.0;
  std::vector<geometry::CameraPose> placed;
  for (const FlightSequence& s : flights) {
    for (size_t i = 0; i < s.size(); ++i) {
      EXPECT_EQ(s[i].timestamp_us, static_cast<int64_t>(i) * 500000);
      placed.push_back(s[i].pose);
      lowest = std::min(lowest, s[i].pose.position.z());
      EXPECT_LE(s[i].pose.position.head<2>().cwiseAbs().maxCoeff(), 0.45 * area + 1e-6);
      // Hand-held cameras are held upright: their y (down) axes point down in the placed world.
      level += -s[i].pose.orientation.toRotationMatrix().col(1).z();
      ++frames;
    }
  }
  ASSERT_EQ(frames, poses.size());
  EXPECT_NEAR(lowest, altitude, 1e-6);
  EXPECT_GT(level / frames, 0.95);
  // A similarity: distances scale by one factor, relative rotations are kept.
  for (size_t i = 1; i < poses.size(); i += 37) {
    const size_t j = (i * 7919) % poses.size();
    EXPECT_NEAR((placed[i].position - placed[j].position).norm(),
                placement.scale * (poses[i].pose.position - poses[j].pose.position).norm(), 1e-6);
    EXPECT_NEAR(geometry::OrientationErrorDeg(placed[i].orientation, placed[j].orientation),
                geometry::OrientationErrorDeg(poses[i].pose.orientation, poses[j].pose.orientation), 1e-5);
  }
  std::printf("KingsCollege: %zu frames in %zu sequences, scale %.3f\n", frames, flights.size(), placement.scale);
}

TEST(SynthTrajectory, MalformedLabelFileSaysWhere) {
  const ScratchDirectory scratch("bad-labels");
  const fs::path file = scratch.path() / "dataset_train.txt";
  std::ofstream(file) << "Visual Landmark Dataset V1\nImageFile, Camera Position [X Y Z W P Q R]\n\n"
                      << "seq1/frame00001.png 1 2 3 1 0 0 0\nseq1/frame00002.png 1 2 three 1 0 0 0\n";
  try {
    ReadCambridgeLabels(file);
    FAIL() << "no error for a malformed line";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("dataset_train.txt:5:"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace kestrel::synth
