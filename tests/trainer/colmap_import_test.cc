// `kestrel import colmap`'s library: a COLMAP model written here from the redkitchen poses (text,
// and its binary twin) imports to the poses and split the 7-Scenes loader gives; scale,
// reference-point similarity, intrinsics, and bad rows named by file and line.
#include "trainer/import/colmap_import.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cstring>
#include <fstream>
#include <nlohmann/json.hpp>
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

fs::path RedKitchen() { return SharedData() / "7scenes-redkitchen"; }

// Every frame of redkitchen, 7-Scenes loader, in its order (seq-01, then seq-02).
std::vector<data::FrameRecord> KitchenFrames(data::Split split) {
  return data::LoadDataset(RedKitchen(), split, data::DatasetFormat::kSevenScenes).frames;
}

// What COLMAP stores for a frame: q_cw and t with X_c = R_cw X + t, the image name relative to
// the images folder.
struct ColmapRow {
  Eigen::Quaterniond q_cw;
  Eigen::Vector3d t;
  std::string name;
};

std::vector<ColmapRow> RowsOf(const std::vector<data::FrameRecord>& frames) {
  std::vector<ColmapRow> rows;
  for (const data::FrameRecord& f : frames) {
    const Eigen::Quaterniond q_cw = f.pose.orientation.conjugate();
    rows.push_back({q_cw, -(q_cw * f.pose.position), f.image.lexically_relative(RedKitchen()).generic_string()});
  }
  return rows;
}

void WriteText(const fs::path& dir, const std::vector<ColmapRow>& rows) {
  fs::create_directories(dir);
  std::ofstream cameras(dir / "cameras.txt");
  cameras << "# Camera list with one line of data per camera:\n#   CAMERA_ID, MODEL, WIDTH, HEIGHT, PARAMS[]\n"
          << "1 PINHOLE 640 480 585 585 320 240\n";
  std::ofstream images(dir / "images.txt");
  images << "# Image list with two lines of data per image:\n"
            "#   IMAGE_ID, QW, QX, QY, QZ, TX, TY, TZ, CAMERA_ID, NAME\n#   POINTS2D[] as (X, Y, POINT3D_ID)\n";
  images.precision(17);
  for (size_t i = 0; i < rows.size(); ++i) {
    const ColmapRow& r = rows[i];
    images << i + 1 << ' ' << r.q_cw.w() << ' ' << r.q_cw.x() << ' ' << r.q_cw.y() << ' ' << r.q_cw.z() << ' '
           << r.t.x() << ' ' << r.t.y() << ' ' << r.t.z() << " 1 " << r.name << '\n';
    images << (i % 2 == 0 ? "" : "12.5 30.25 -1 100.0 200.0 7") << '\n';  // 2D points: none, or two
  }
}

template <typename T>
void Put(std::string* out, T value) {
  char bytes[sizeof(T)];
  std::memcpy(bytes, &value, sizeof(T));
  out->append(bytes, sizeof(T));
}

void WriteBinary(const fs::path& dir, const std::vector<ColmapRow>& rows) {
  fs::create_directories(dir);
  std::string cameras;
  Put<uint64_t>(&cameras, 1);
  Put<int32_t>(&cameras, 1);
  Put<int32_t>(&cameras, 1);  // PINHOLE
  Put<uint64_t>(&cameras, 640);
  Put<uint64_t>(&cameras, 480);
  for (const double p : {585.0, 585.0, 320.0, 240.0}) Put(&cameras, p);
  std::ofstream(dir / "cameras.bin", std::ios::binary) << cameras;
  std::string images;
  Put<uint64_t>(&images, rows.size());
  for (size_t i = 0; i < rows.size(); ++i) {
    const ColmapRow& r = rows[i];
    Put<int32_t>(&images, int32_t(i + 1));
    for (const double v : {r.q_cw.w(), r.q_cw.x(), r.q_cw.y(), r.q_cw.z(), r.t.x(), r.t.y(), r.t.z()}) Put(&images, v);
    Put<int32_t>(&images, 1);
    images += r.name;
    images += '\0';
    Put<uint64_t>(&images, i % 2);  // 2D points: none, or one
    if (i % 2 == 1) {
      Put(&images, 12.5);
      Put(&images, 30.25);
      Put<int64_t>(&images, -1);
    }
  }
  std::ofstream(dir / "images.bin", std::ios::binary) << images;
}

void ExpectSameFrames(const std::vector<data::FrameRecord>& expected, const std::vector<data::FrameRecord>& got,
                      double scale = 1.0) {
  ASSERT_EQ(got.size(), expected.size());
  for (size_t i = 0; i < got.size(); ++i) {
    ASSERT_TRUE(fs::equivalent(got[i].image, expected[i].image)) << got[i].image << " vs " << expected[i].image;
    EXPECT_LT((got[i].pose.position - scale * expected[i].pose.position).cwiseAbs().maxCoeff(), 1e-6) << i;
    EXPECT_LT((got[i].pose.orientation.coeffs() - expected[i].pose.orientation.coeffs()).cwiseAbs().maxCoeff(), 1e-6)
        << i;
    EXPECT_GE(got[i].pose.orientation.w(), 0);
  }
}

ColmapImportOptions Options(const fs::path& model, const fs::path& out) {
  ColmapImportOptions options;
  options.model = model;
  options.images = RedKitchen();
  options.out = out;
  options.split.test_folders = {"seq-02"};
  return options;
}

std::string ErrorOf(const ColmapImportOptions& options) {
  try {
    ImportColmap(options);
  } catch (const std::exception& error) {
    return error.what();
  }
  return "";
}

TEST(ColmapImport, TextAndBinaryModelsGiveTheSevenScenesPosesAndSplit) {
  ScratchDir dir;
  const std::vector<ColmapRow> rows = RowsOf(KitchenFrames(data::Split::kAll));
  WriteText(dir.path() / "text", rows);
  WriteBinary(dir.path() / "binary", rows);
  for (const char* format : {"text", "binary"}) {
    SCOPED_TRACE(format);
    const fs::path out = dir.path() / (std::string(format) + "-out");
    const ColmapImportReport report = ImportColmap(Options(dir.path() / format, out));
    EXPECT_EQ(report.binary, std::string(format) == "binary");
    EXPECT_EQ(report.images, 600);
    EXPECT_EQ(report.written.train_frames, 450);
    EXPECT_EQ(report.written.test_frames, 150);
    EXPECT_TRUE(report.bad.items().empty());
    EXPECT_EQ(data::DetectFormat(out), data::DatasetFormat::kPoseList);
    ExpectSameFrames(KitchenFrames(data::Split::kTrain), data::LoadDataset(out, data::Split::kTrain).frames);
    ExpectSameFrames(KitchenFrames(data::Split::kTest), data::LoadDataset(out, data::Split::kTest).frames);

    const data::CameraTable cameras = data::ReadCameraTable(out);
    ASSERT_EQ(cameras.cameras.size(), 1u);
    const data::Dataset test = data::LoadDataset(out, data::Split::kTest);
    const data::CameraIntrinsics* camera = cameras.Find(out, test.frames[7].image);
    ASSERT_NE(camera, nullptr);
    EXPECT_EQ(camera->model, "PINHOLE");
    EXPECT_EQ(camera->width, 640);
    EXPECT_EQ(camera->fx, 585);
    EXPECT_EQ(camera->cy, 240);
  }
}

TEST(ColmapImport, TestEveryNthFrameAndScale) {
  ScratchDir dir;
  const std::vector<data::FrameRecord> all = KitchenFrames(data::Split::kAll);
  WriteText(dir.path() / "model", RowsOf(all));
  ColmapImportOptions options = Options(dir.path() / "model", dir.path() / "out");
  options.split = SplitOptions{};
  options.split.test_every = 8;
  options.scale = 2.5;
  const ColmapImportReport report = ImportColmap(options);
  EXPECT_EQ(report.written.test_frames, 75);  // frames 0, 8, ..., 592 of the 600
  std::vector<data::FrameRecord> train, test;
  for (size_t i = 0; i < all.size(); ++i) (i % 8 == 0 ? test : train).push_back(all[i]);
  ExpectSameFrames(train, data::LoadDataset(options.out, data::Split::kTrain).frames, 2.5);
  ExpectSameFrames(test, data::LoadDataset(options.out, data::Split::kTest).frames, 2.5);
}

TEST(ColmapImport, ReferencePointsFitTheSimilarity) {
  ScratchDir dir;
  const std::vector<data::FrameRecord> all = KitchenFrames(data::Split::kTest);
  WriteBinary(dir.path() / "model", RowsOf(all));
  // The target frame: 0.5 x, rotated 40 degrees about (1, 2, 3), moved.
  const double scale = 0.5;
  const Eigen::Quaterniond rotation(Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, 3).normalized()));
  const Eigen::Vector3d translation(10, -4, 2);
  std::ofstream reference(dir.path() / "reference.txt");
  reference.precision(17);
  reference << "# image X Y Z\n";
  for (const size_t i : {0, 40, 90, 149}) {
    const Eigen::Vector3d p = scale * (rotation * all[i].pose.position) + translation;
    reference << all[i].image.lexically_relative(RedKitchen()).generic_string() << ' ' << p.x() << ' ' << p.y() << ' '
              << p.z() << '\n';
  }
  reference.close();
  ColmapImportOptions options = Options(dir.path() / "model", dir.path() / "out");
  options.split = SplitOptions{};
  options.reference = dir.path() / "reference.txt";
  const ColmapImportReport report = ImportColmap(options);
  EXPECT_EQ(report.similarity.reference_points, 4);
  EXPECT_NEAR(report.similarity.scale, scale, 1e-9);
  EXPECT_LT(report.similarity.reference_rms_m, 1e-9);
  const std::vector<data::FrameRecord> got = data::LoadDataset(options.out, data::Split::kTrain).frames;
  ASSERT_EQ(got.size(), all.size());
  for (size_t i = 0; i < got.size(); ++i) {
    const geometry::CameraPose want = geometry::TransformWorld(all[i].pose, scale, rotation, translation);
    EXPECT_LT(geometry::PositionError(got[i].pose, want), 1e-6) << i;
    EXPECT_LT(QuaternionDiff(got[i].pose.orientation, want.orientation), 1e-9) << i;
  }
  // Three points on one line fix no rotation.
  std::ofstream(options.reference) << "seq-02/frame-000000.color.jpg 0 0 0\nseq-02/frame-000001.color.jpg 1 0 0\n";
  EXPECT_NE(ErrorOf(options).find("at least 3"), std::string::npos) << ErrorOf(options);
}

TEST(ColmapImport, BadRowsAreNamedByFileAndLineAndSkipBadLeavesThemOut) {
  ScratchDir dir;
  std::vector<ColmapRow> rows = RowsOf(KitchenFrames(data::Split::kTest));
  rows.resize(20);
  rows[4].name = "seq-02/no-such-frame-000004.color.jpg";
  WriteText(dir.path() / "model", rows);
  // images.txt: 3 comment lines, then two lines per image, so image k is on line 2 k + 2.
  // Image 8 (line 18) gets a bad number; image 12's quaternion (line 26) is not unit length.
  std::ifstream in(dir.path() / "model" / "images.txt");
  std::vector<std::string> lines;
  for (std::string line; std::getline(in, line);) lines.push_back(line);
  in.close();
  lines[17].replace(lines[17].find(' ') + 1, 1, "x");
  lines[25] = "12 0.5 0.1 0.1 0.1 1 2 3 1 seq-02/frame-000011.color.jpg";
  std::ofstream out(dir.path() / "model" / "images.txt");
  for (const std::string& line : lines) out << line << '\n';
  out.close();

  ColmapImportOptions options = Options(dir.path() / "model", dir.path() / "out");
  options.split = SplitOptions{};
  const std::string error = ErrorOf(options);
  EXPECT_NE(error.find("3 bad rows"), std::string::npos) << error;
  EXPECT_NE(error.find("images.txt:18: QW: 'x"), std::string::npos) << error;
  EXPECT_NE(error.find("images.txt:26: image 12"), std::string::npos) << error;
  EXPECT_NE(error.find("norm"), std::string::npos) << error;
  EXPECT_NE(error.find("images.txt:12: image 5: "), std::string::npos) << error;
  EXPECT_NE(error.find("does not exist"), std::string::npos) << error;
  EXPECT_FALSE(fs::exists(options.out / "poses_train.txt"));

  options.skip_bad = true;
  const ColmapImportReport report = ImportColmap(options);
  EXPECT_EQ(report.bad.items().size(), 3u);
  EXPECT_EQ(report.written.train_frames, 17);
  EXPECT_NE(report.bad.Report().find("left out 3 bad rows: 2 bad labels, 1 missing image"), std::string::npos)
      << report.bad.Report();
}

// A COLMAP depth map: "W&H&1&", then W * H float32.
void WriteDepthMap(const fs::path& file, int width, int height, size_t values) {
  fs::create_directories(file.parent_path());
  std::string bytes = std::to_string(width) + "&" + std::to_string(height) + "&1&";
  for (size_t i = 0; i < values; ++i) Put<float>(&bytes, 1.5f);
  std::ofstream(file, std::ios::binary) << bytes;
}

TEST(ColmapImport, DepthMapsAreListedWithTheirScale) {
  ScratchDir dir;
  std::vector<ColmapRow> rows = RowsOf(KitchenFrames(data::Split::kTest));
  rows.resize(4);
  WriteBinary(dir.path() / "model", rows);
  const fs::path depth = dir.path() / "dense" / "stereo" / "depth_maps";
  WriteDepthMap(depth / (rows[0].name + ".geometric.bin"), 8, 6, 48);
  WriteDepthMap(depth / (rows[1].name + ".photometric.bin"), 8, 6, 48);
  WriteDepthMap(depth / (rows[2].name + ".geometric.bin"), 8, 6, 47);  // truncated
  ColmapImportOptions options = Options(dir.path() / "model", dir.path() / "out");
  options.split = SplitOptions{};
  options.depth_maps = depth;
  options.scale = 0.25;
  const std::string error = ErrorOf(options);
  EXPECT_NE(error.find(rows[2].name + ".geometric.bin: depth map 8x6x1 should be"), std::string::npos) << error;

  options.skip_bad = true;
  const ColmapImportReport report = ImportColmap(options);
  EXPECT_EQ(report.written.train_frames, 3);
  EXPECT_EQ(report.written.depth_maps, 2);
  const nlohmann::json table = nlohmann::json::parse(std::ifstream(options.out / data::kCameraTableFile));
  const nlohmann::json& maps = table.at("depth_maps");
  ASSERT_EQ(maps.size(), 2u);
  // Keyed by the image as the pose list names it: relative to the output folder, or absolute
  // when the two share no top folder (where the checkout and the temporary folder lie decides).
  std::string first;
  for (const auto& [name, entry] : maps.items()) {
    const fs::path listed = fs::path(name).is_absolute() ? fs::path(name) : options.out / name;
    if (fs::equivalent(listed, RedKitchen() / rows[0].name)) first = name;
  }
  ASSERT_FALSE(first.empty()) << maps.dump();
  EXPECT_EQ(maps.at(first).at("file"), "../dense/stereo/depth_maps/" + rows[0].name + ".geometric.bin");  // as images
  EXPECT_EQ(maps.at(first).at("scale"), 0.25);
  EXPECT_TRUE(fs::equivalent(options.out / maps.at(first).at("file").get<std::string>(),
                             depth / (rows[0].name + ".geometric.bin")));
}

TEST(ColmapImport, TruncatedBinaryFileNamesTheByte) {
  ScratchDir dir;
  std::vector<ColmapRow> rows = RowsOf(KitchenFrames(data::Split::kTest));
  rows.resize(3);
  WriteBinary(dir.path() / "model", rows);
  const fs::path images = dir.path() / "model" / "images.bin";
  fs::resize_file(images, fs::file_size(images) - 30);
  const std::string error = ErrorOf(Options(dir.path() / "model", dir.path() / "out"));
  EXPECT_NE(error.find("images.bin: byte "), std::string::npos) << error;
  EXPECT_NE(error.find("truncated"), std::string::npos) << error;
  EXPECT_NE(ErrorOf(Options(dir.path() / "nothing", dir.path() / "out")).find("not a COLMAP model"), std::string::npos);
}

}  // namespace
}  // namespace kestrel::import
