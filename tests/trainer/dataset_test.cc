// Dataset loaders on the real files in ../shared/data and on broken copies of their formats.
#include "trainer/data/dataset.h"

#include <gtest/gtest.h>

#include <fstream>
#include <iterator>
#include <map>
#include <set>
#include <stdexcept>
#include <string>
#include <vector>

#include <opencv2/imgcodecs.hpp>

#include "tests/trainer/test_data.h"

namespace kestrel::data {
namespace {

namespace fs = std::filesystem;
using kestrel::testing::ScratchDir;
using kestrel::testing::SharedData;

// The message of the std::runtime_error that `load` throws ("" when it throws none).
template <typename Load>
std::string ErrorOf(Load load) {
  try {
    load();
  } catch (const std::runtime_error& error) {
    return error.what();
  }
  return "";
}

std::string ReadBytes(const fs::path& file) {
  std::ifstream in(file, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

// A real image file's bytes (the loader checks that images are image files): a 640x480 PNG of
// the 7-Scenes format sample, or a JPEG of redkitchen.
const std::string& RealPng() {
  static const std::string bytes =
      ReadBytes(SharedData() / "7scenes-format-sample" / "seq-01" / "frame-000150.color.png");
  return bytes;
}
const std::string& RealJpeg() {
  static const std::string bytes = ReadBytes(SharedData() / "7scenes-redkitchen" / "seq-01" / "frame-000000.color.jpg");
  return bytes;
}

// Frames must come by recording, then strictly increasing frame number.
void ExpectOrdered(const Dataset& dataset) {
  std::set<std::string> finished;
  for (size_t i = 1; i < dataset.frames.size(); ++i) {
    const FrameRecord& a = dataset.frames[i - 1];
    const FrameRecord& b = dataset.frames[i];
    if (a.recording == b.recording) {
      ASSERT_LT(a.frame_number, b.frame_number) << b.image;
    } else {
      finished.insert(a.recording);
      ASSERT_EQ(finished.count(b.recording), 0u) << "recording " << b.recording << " appears twice";
    }
  }
}

TEST(DatasetTest, SevenScenesRedKitchenSplits) {
  const fs::path root = SharedData() / "7scenes-redkitchen";
  EXPECT_EQ(DetectFormat(root), DatasetFormat::kSevenScenes);
  const Dataset train = LoadDataset(root, Split::kTrain);
  const Dataset test = LoadDataset(root, Split::kTest);
  EXPECT_EQ(train.format, DatasetFormat::kSevenScenes);
  ASSERT_EQ(train.frames.size(), 450u);
  ASSERT_EQ(test.frames.size(), 150u);
  for (size_t i = 0; i < train.frames.size(); ++i) {
    EXPECT_EQ(train.frames[i].recording, "seq-01");
    EXPECT_EQ(train.frames[i].frame_number, int64_t(i));
  }
  for (const FrameRecord& frame : test.frames) EXPECT_EQ(frame.recording, "seq-02");
  EXPECT_EQ(train.frames[7].image, root / "seq-01" / "frame-000007.color.jpg");
  // seq-01/frame-000150.pose.txt, row by row: c = last column.
  const geometry::CameraPose& pose = train.frames[150].pose;
  EXPECT_NEAR(pose.position.x(), -9.128706500000000057e-01, 1e-12);
  EXPECT_NEAR(pose.position.y(), -3.438866700000000054e-01, 1e-12);
  EXPECT_NEAR(pose.position.z(), 7.598609299999999900e-01, 1e-12);
  // The file's rotation block has singular values ~0.99993: the label is its nearest rotation.
  const Eigen::Matrix3d r = pose.orientation.toRotationMatrix();
  EXPECT_NEAR(r(0, 0), 7.035210699999999706e-01, 2e-4);
  EXPECT_NEAR(r(1, 2), 5.475409700000000157e-02, 2e-4);
  EXPECT_NEAR(r(2, 1), 1.970321399999999945e-01, 2e-4);
  EXPECT_GE(pose.orientation.w(), 0);
  EXPECT_EQ(LoadDataset(root, Split::kAll).frames.size(), 600u);
}

TEST(DatasetTest, SevenScenesOriginalBytesEqualTheRedKitchenFrames) {
  const fs::path sample_root = SharedData() / "7scenes-format-sample";
  const Dataset sample = LoadDataset(sample_root, Split::kAll);  // no split files: every seq-XX
  const Dataset kitchen = LoadDataset(SharedData() / "7scenes-redkitchen", Split::kTrain);
  ASSERT_EQ(sample.frames.size(), 5u);
  for (int i = 0; i < 5; ++i) {
    const FrameRecord& frame = sample.frames[i];
    EXPECT_EQ(frame.frame_number, 150 + i);
    EXPECT_EQ(frame.image.extension(), ".png");
    const geometry::CameraPose& expected = kitchen.frames[150 + i].pose;
    EXPECT_LT(geometry::PositionError(frame.pose, expected), 1e-7) << frame.image;
    EXPECT_LT(geometry::OrientationErrorDeg(frame.pose.orientation, expected.orientation), 1e-4) << frame.image;
  }
  EXPECT_NE(ErrorOf([&] { LoadDataset(sample_root, Split::kTrain); }).find("TrainSplit.txt"), std::string::npos);
}

TEST(DatasetTest, CambridgeLabelsOfAllFiveScenes) {
  // Frames per file (header and blank lines not counted); GreatCourt's train file of this copy
  // holds 1531 frames.
  const std::map<std::string, std::pair<size_t, size_t>> counts = {{"KingsCollege", {1220, 343}},
                                                                   {"OldHospital", {895, 182}},
                                                                   {"ShopFacade", {231, 103}},
                                                                   {"StMarysChurch", {1487, 530}},
                                                                   {"GreatCourt", {1531, 760}}};
  LoadOptions labels_only;
  labels_only.require_images = false;
  for (const auto& [scene, count] : counts) {
    const fs::path root = SharedData() / "cambridge-labels" / scene;
    EXPECT_EQ(DetectFormat(root), DatasetFormat::kCambridge);
    const Dataset train = LoadDataset(root, Split::kTrain, DatasetFormat::kAuto, labels_only);
    const Dataset test = LoadDataset(root, Split::kTest, DatasetFormat::kAuto, labels_only);
    EXPECT_EQ(train.frames.size(), count.first) << scene;
    EXPECT_EQ(test.frames.size(), count.second) << scene;
    ExpectOrdered(train);
    ExpectOrdered(test);
    for (const FrameRecord& frame : train.frames) {
      ASSERT_GE(frame.pose.orientation.w(), 0);
      ASSERT_NEAR(frame.pose.orientation.norm(), 1, 1e-12);
    }
  }
}

TEST(DatasetTest, CambridgeOrderAndConversion) {
  LoadOptions labels_only;
  labels_only.require_images = false;
  const fs::path root = SharedData() / "cambridge-labels" / "StMarysChurch";
  const Dataset train = LoadDataset(root, Split::kTrain, DatasetFormat::kCambridge, labels_only);
  // Recordings in natural order: seq1, seq2, seq4, ..., seq9, seq10, ...
  std::vector<std::string> recordings;
  for (const FrameRecord& frame : train.frames) {
    if (recordings.empty() || recordings.back() != frame.recording) recordings.push_back(frame.recording);
  }
  const std::vector<std::string> expected = {"seq1", "seq2",  "seq4",  "seq6",  "seq7", "seq8",
                                             "seq9", "seq10", "seq11", "seq12", "seq14"};
  EXPECT_EQ(recordings, expected);
  // Line 4 of the file, "seq12/frame00002.png -143.175900 -0.429609 168.330800 0.986894 -0.058949
  // 0.146606 -0.032748", lands among seq12's frames, with q_wc = conj(q_cw).
  const FrameRecord* frame = nullptr;
  for (const FrameRecord& f : train.frames) {
    if (f.recording == "seq12" && f.frame_number == 2) frame = &f;
  }
  ASSERT_NE(frame, nullptr);
  EXPECT_EQ(frame->image, root / "seq12" / "frame00002.png");
  EXPECT_DOUBLE_EQ(frame->pose.position.x(), -143.1759);
  EXPECT_DOUBLE_EQ(frame->pose.position.z(), 168.3308);
  const Eigen::Quaterniond q_cw = Eigen::Quaterniond(0.986894, -0.058949, 0.146606, -0.032748).normalized();
  EXPECT_NEAR(frame->pose.orientation.w(), q_cw.w(), 1e-12);
  EXPECT_NEAR(frame->pose.orientation.x(), -q_cw.x(), 1e-12);
  EXPECT_NEAR(frame->pose.orientation.y(), -q_cw.y(), 1e-12);
  EXPECT_NEAR(frame->pose.orientation.z(), -q_cw.z(), 1e-12);
}

TEST(DatasetTest, CambridgeWithoutImagesNamesTheMissingImage) {
  const fs::path root = SharedData() / "cambridge-labels" / "ShopFacade";
  const std::string error = ErrorOf([&] { LoadDataset(root, Split::kTest); });
  EXPECT_NE(error.find("dataset_test.txt:4"), std::string::npos) << error;
  EXPECT_NE(error.find(".png does not exist"), std::string::npos) << error;
}

// A minimal 7-Scenes folder with one sequence of `frames` frames, identity poses.
void WriteSevenScenes(const ScratchDir& dir, int frames, bool images = true) {
  dir.Write("TrainSplit.txt", "sequence1\r\n");
  for (int i = 0; i < frames; ++i) {
    char stem[32];
    std::snprintf(stem, sizeof(stem), "seq-01/frame-%06d", i);
    dir.Write(std::string(stem) + ".pose.txt",
              "1\t0\t0\t" + std::to_string(i) + "\r\n0 1 0 0\r\n0 0 1 0\r\n0 0 0 1\r\n");
    if (images) dir.Write(std::string(stem) + ".color.png", RealPng());
  }
}

TEST(DatasetTest, SevenScenesErrorsNameFileAndLine) {
  {
    ScratchDir dir;
    WriteSevenScenes(dir, 3);
    dir.Write("seq-01/frame-000001.pose.txt", "1 0 0 0\n0 1 O 0\n0 0 1 0\n0 0 0 1\n");
    const std::string error = ErrorOf([&] { LoadDataset(dir.path(), Split::kTrain); });
    EXPECT_NE(error.find("frame-000001.pose.txt:2: element (2, 3): 'O' is not a finite number"), std::string::npos)
        << error;
  }
  {
    ScratchDir dir;
    WriteSevenScenes(dir, 2);
    dir.Write("seq-01/frame-000000.pose.txt", "1 0 0 0\n0 1 0 0\n0 0 1 0\n");
    EXPECT_NE(ErrorOf([&] { LoadDataset(dir.path(), Split::kTrain); }).find("expected 4 rows"), std::string::npos);
  }
  {
    ScratchDir dir;
    WriteSevenScenes(dir, 2);
    dir.Write("seq-01/frame-000000.pose.txt", "2 0 0 0\n0 1 0 0\n0 0 1 0\n0 0 0 1\n");
    EXPECT_NE(ErrorOf([&] { LoadDataset(dir.path(), Split::kTrain); }).find("not a rotation"), std::string::npos);
  }
  {
    ScratchDir dir;
    WriteSevenScenes(dir, 2);
    dir.Write("seq-01/frame-000001.pose.txt", "1 0 0 0\n0 1 0 0\n0 0 1 0\n0 0 0 1 5\n");
    EXPECT_NE(ErrorOf([&] { LoadDataset(dir.path(), Split::kTrain); }).find("frame-000001.pose.txt:4"),
              std::string::npos);
    dir.Write("seq-01/frame-000001.pose.txt", "\n1 0 0 0\n0 1 0 0\n0 0 1 0\n0 0 1 1\n");
    EXPECT_NE(ErrorOf([&] {
                LoadDataset(dir.path(), Split::kTrain);
              }).find("frame-000001.pose.txt:5: last row of the pose matrix is not 0 0 0 1"),
              std::string::npos);
  }
  {
    ScratchDir dir;
    WriteSevenScenes(dir, 2);
    dir.Write("TrainSplit.txt", "sequence1\nseq2\n");
    EXPECT_NE(ErrorOf([&] {
                LoadDataset(dir.path(), Split::kTrain);
              }).find("TrainSplit.txt:2: expected 'sequenceN', found 'seq2'"),
              std::string::npos);
  }
  {
    // A number past int used to escape as std::out_of_range (found by fuzzing:
    // tests/fuzz/corpus/seven_scenes_split/regression-number-past-int).
    ScratchDir dir;
    WriteSevenScenes(dir, 2);
    dir.Write("TrainSplit.txt", "sequence1\nsequence00099999999999\n");
    EXPECT_NE(ErrorOf([&] {
                LoadDataset(dir.path(), Split::kTrain);
              }).find("TrainSplit.txt:2: expected 'sequenceN' with N below 10^9, found 'sequence00099999999999'"),
              std::string::npos);
  }
  {
    ScratchDir dir;
    WriteSevenScenes(dir, 2);
    dir.Write("TrainSplit.txt", "sequence1\nsequence3\n");
    EXPECT_NE(ErrorOf([&] { LoadDataset(dir.path(), Split::kTrain); }).find("seq-03 does not exist"),
              std::string::npos);
  }
}

// cameras.json values the frames' intrinsics cannot be: each error names the file and the field
// (found by fuzzing: tests/fuzz/corpus/camera_intrinsics/regression-*; a width of 1e300 was
// undefined behaviour in the conversion to int64).
TEST(DatasetTest, CameraTableErrorsNameTheField) {
  const std::string camera =
      R"({"id": 1, "model": "PINHOLE", "width": 640, "height": 480, "params": [585, 585, 320, 240], )"
      R"("fx": 585, "fy": 585, "cx": 320, "cy": 240})";
  const auto table = [](const std::string& cameras, const std::string& images = "{}") {
    return R"({"cameras": [)" + cameras + R"(], "images": )" + images + "}";
  };
  const auto error_of = [](const std::string& text) {
    return ErrorOf([&] { ParseCameraTable(text, "d/cameras.json"); });
  };
  const auto with = [&camera](const std::string& field, const std::string& value) {
    const size_t at = camera.find("\"" + field + "\": ") + field.size() + 4;
    return camera.substr(0, at) + value + camera.substr(camera.find_first_of(",}", at));
  };
  EXPECT_EQ(error_of(table(camera, R"({"a.png": 1})")), "");
  EXPECT_EQ(error_of(table(with("fx", "-585"))), "d/cameras.json: cameras[0].fx: -585 is not a positive finite number");
  EXPECT_EQ(error_of(table(with("fy", "true"))), "d/cameras.json: cameras[0].fy: true is not a number");
  EXPECT_EQ(error_of(table(with("width", "1e300"))), "d/cameras.json: cameras[0].width: 1e+300 is not an integer");
  EXPECT_EQ(error_of(table(with("id", "18446744073709551615"))),
            "d/cameras.json: cameras[0].id: 18446744073709551615 is not an integer");
  EXPECT_EQ(error_of(table(with("height", "0"))),
            "d/cameras.json: cameras[0].width, height: 640 x 0 is neither an image size nor 0 x 0 (the image's own)");
  EXPECT_EQ(error_of(table(camera + ", " + camera)),
            "d/cameras.json: cameras[1].id: 1 is the id of an earlier camera too");
  EXPECT_EQ(error_of(table(camera, R"({"a.png": 2})")),
            "d/cameras.json: images[\"a.png\"]: camera 2 is not in 'cameras'");
  std::string scalar_params = camera;
  scalar_params.replace(camera.find("[585, 585, 320, 240]"), 20, "5");
  EXPECT_EQ(error_of(table(scalar_params)), "d/cameras.json: cameras[0].params: 5 is not an array");
}

TEST(DatasetTest, SevenScenesMissingImage) {
  ScratchDir dir;
  WriteSevenScenes(dir, 3);
  fs::remove(dir.path() / "seq-01" / "frame-000002.color.png");
  const std::string error = ErrorOf([&] { LoadDataset(dir.path(), Split::kTrain); });
  EXPECT_NE(error.find("frame-000002.color.png nor .color.jpg"), std::string::npos) << error;
  LoadOptions labels_only;
  labels_only.require_images = false;
  EXPECT_EQ(LoadDataset(dir.path(), Split::kTrain, DatasetFormat::kAuto, labels_only).frames.size(), 3u);
}

TEST(DatasetTest, CambridgeErrorsNameFileAndLine) {
  LoadOptions labels_only;
  labels_only.require_images = false;
  const std::string header = "Visual Landmark Dataset V1\nImageFile, Camera Position [X Y Z W P Q R]\n\n";
  ScratchDir dir;
  dir.Write("dataset_train.txt", header + "seq1/frame00002.png 1 2 3 1 0 0 0\nseq1/frame00001.png 1 2 3 1 0 0\n");
  EXPECT_NE(ErrorOf([&] {
              LoadDataset(dir.path(), Split::kTrain, DatasetFormat::kAuto, labels_only);
            }).find("dataset_train.txt:5: expected 'seqN/frameNNNNN.png X Y Z W P Q R' (8 fields), found 7"),
            std::string::npos);
  dir.Write("dataset_train.txt", header + "seq1/frame00002.png 1 2 3 0.5 0 0 0\n");
  EXPECT_NE(ErrorOf([&] {
              LoadDataset(dir.path(), Split::kTrain, DatasetFormat::kAuto, labels_only);
            }).find("dataset_train.txt:4: quaternion has norm 0.5"),
            std::string::npos);
  dir.Write("dataset_train.txt", header + "seq1/frame00002.png 1 nan 3 1 0 0 0\n");
  EXPECT_NE(ErrorOf([&] {
              LoadDataset(dir.path(), Split::kTrain, DatasetFormat::kAuto, labels_only);
            }).find("dataset_train.txt:4: Y: 'nan' is not a finite number"),
            std::string::npos);
  dir.Write("dataset_train.txt", header + "seq1/frame00002.png 1 2 3 1 0 0 0\nseq1/frame00002.png 1 2 3 1 0 0 0\n");
  EXPECT_NE(ErrorOf([&] {
              LoadDataset(dir.path(), Split::kTrain, DatasetFormat::kAuto, labels_only);
            }).find("same recording 'seq1' and frame number 2"),
            std::string::npos);
  dir.Write("dataset_train.txt", header + "frame00002.png 1 2 3 1 0 0 0\n");
  EXPECT_NE(ErrorOf([&] {
              LoadDataset(dir.path(), Split::kTrain, DatasetFormat::kAuto, labels_only);
            }).find("is not of the form seqN/frameNNNNN.png"),
            std::string::npos);
}

// A position the model's Q15.16 output cannot hold (1e300 overflows the loss; 40 km is past
// +-kMaxPositionCoordinate) is a bad label in every format, named with file and line.
TEST(DatasetBadItemsTest, ImplausiblePositionsAreBadLabelsInEveryFormat) {
  LoadOptions labels_only;
  labels_only.require_images = false;
  {
    ScratchDir dir;
    dir.Write("poses.txt", "a/0001.jpg 1 2 3 1 0 0 0\na/0002.jpg 1 1e300 3 1 0 0 0\na/0003.jpg -40000 2 3 1 0 0 0\n");
    const std::string file = (dir.path() / "poses.txt").string();
    const std::string error = ErrorOf([&] { LoadDataset(dir.path(), Split::kAll, DatasetFormat::kAuto, labels_only); });
    EXPECT_NE(error.find(file + ":2: position y = 1e+300 m lies outside +-30000 m"), std::string::npos) << error;
    EXPECT_NE(error.find(file + ":3: position x = -40000 m lies outside +-30000 m"), std::string::npos) << error;
    LoadOptions skip = labels_only;
    skip.skip_bad = true;
    EXPECT_EQ(LoadDataset(dir.path(), Split::kAll, DatasetFormat::kAuto, skip).frames.size(), 1u);
  }
  {
    ScratchDir dir;
    dir.Write("dataset_train.txt",
              "Visual Landmark Dataset V1\nImageFile, Camera Position [X Y Z W P Q R]\n\n"
              "seq1/frame00001.png 1 2 3 1 0 0 0\nseq1/frame00002.png 1 2 30000.5 1 0 0 0\n");
    EXPECT_NE(ErrorOf([&] {
                LoadDataset(dir.path(), Split::kTrain, DatasetFormat::kAuto, labels_only);
              }).find("dataset_train.txt:5: position z = 30000.5 m lies outside"),
              std::string::npos);
  }
  {
    ScratchDir dir;
    WriteSevenScenes(dir, 2);
    dir.Write("seq-01/frame-000001.pose.txt", "1 0 0 0\n0 1 0 5e4\n0 0 1 0\n0 0 0 1\n");
    EXPECT_NE(ErrorOf([&] {
                LoadDataset(dir.path(), Split::kTrain);
              }).find("frame-000001.pose.txt: position y = 50000 m lies outside +-30000 m"),
              std::string::npos);
  }
}

TEST(DatasetTest, PoseListFormat) {
  ScratchDir dir;
  dir.Write("poses_train.txt",
            "# image x y z qw qx qy qz (camera-to-world)\n"
            "\n"
            "flight2/img_0010.png 1 2 3 1 0 0 0\r\n"
            "flight2/img_0002.png 4 5 6 0 0 0 -1\n"
            "flight10/img_0001.png 7 8 9 -0.5 0.5 0.5 0.5\n"
            "flight10/img.0003.png 7 8 9 1 0 0 0\n");
  for (const char* image :
       {"flight2/img_0010.png", "flight2/img_0002.png", "flight10/img_0001.png", "flight10/img.0003.png"}) {
    dir.Write(image, RealJpeg());
  }
  EXPECT_EQ(DetectFormat(dir.path()), DatasetFormat::kPoseList);
  const Dataset train = LoadDataset(dir.path(), Split::kTrain);
  ASSERT_EQ(train.frames.size(), 4u);
  EXPECT_EQ(train.frames[3].frame_number, 3);
  EXPECT_EQ(train.frames[0].recording, "flight2");
  EXPECT_EQ(train.frames[0].frame_number, 2);
  EXPECT_EQ(train.frames[0].image, dir.path() / "flight2" / "img_0002.png");
  EXPECT_DOUBLE_EQ(train.frames[0].pose.orientation.z(), 1) << "w >= 0 representative";
  EXPECT_EQ(train.frames[1].frame_number, 10);
  EXPECT_EQ(train.frames[2].recording, "flight10");
  EXPECT_DOUBLE_EQ(train.frames[2].pose.orientation.w(), 0.5);
  EXPECT_DOUBLE_EQ(train.frames[2].pose.orientation.x(), -0.5);
  EXPECT_DOUBLE_EQ(train.frames[2].pose.position.y(), 8);

  dir.Write("poses_test.txt", "flight3/a.png 1 2 3 1 0 0 0\nflight3/b.png 1 2 3 1 0 0 0\n");
  dir.Write("flight3/a.png", RealJpeg());
  const std::string missing = ErrorOf([&] { LoadDataset(dir.path(), Split::kTest); });
  EXPECT_NE(missing.find("poses_test.txt:2: image " + (dir.path() / "flight3" / "b.png").string() + " does not exist"),
            std::string::npos)
      << missing;
  dir.Write("flight3/b.png", RealJpeg());
  const Dataset test = LoadDataset(dir.path(), Split::kTest);
  EXPECT_EQ(test.frames[0].frame_number, 0) << "no digits in the name: the line's place";
  EXPECT_EQ(test.frames[1].frame_number, 1);
  EXPECT_EQ(LoadDataset(dir.path(), Split::kAll).frames.size(), 6u) << "no poses.txt: train and test";

  // A ninth field names the depth image; a tenth is an error.
  dir.Write("poses_test.txt", "flight3/a.png 1 2 3 1 0 0 0 flight3/a.depth.png\n");
  EXPECT_NE(
      ErrorOf([&] {
        LoadDataset(dir.path(), Split::kTest);
      }).find("poses_test.txt:1: depth image " + (dir.path() / "flight3" / "a.depth.png").string() + " does not exist"),
      std::string::npos);
  dir.Write("flight3/a.depth.png", "");
  EXPECT_EQ(LoadDataset(dir.path(), Split::kTest).frames[0].depth, dir.path() / "flight3" / "a.depth.png");
  dir.Write("poses_test.txt", "flight3/a.png 1 2 3 1 0 0 0 9 9\n");
  EXPECT_NE(ErrorOf([&] {
              LoadDataset(dir.path(), Split::kTest);
            }).find("poses_test.txt:1: expected 'image x y z qw qx qy qz [depth]' (8 or 9 fields), found 10"),
            std::string::npos);
}

TEST(DatasetTest, DetectionNeedsOneFormat) {
  ScratchDir dir;
  EXPECT_NE(ErrorOf([&] { DetectFormat(dir.path()); }).find("no dataset found"), std::string::npos);
  dir.Write("dataset_train.txt", "");
  dir.Write("TrainSplit.txt", "sequence1\n");
  EXPECT_NE(ErrorOf([&] { DetectFormat(dir.path()); }).find("name the format"), std::string::npos);
  EXPECT_NE(ErrorOf([&] { DetectFormat(dir.path() / "absent"); }).find("does not exist"), std::string::npos);
  EXPECT_EQ(ParseDatasetFormat("cambridge"), DatasetFormat::kCambridge);
  EXPECT_EQ(ParseSplit(ToString(Split::kTest)), Split::kTest);
  EXPECT_THROW(ParseSplit("validation"), std::invalid_argument);
}

TEST(DatasetTest, SequencesStayInsideOneRecording) {
  const Dataset all = LoadDataset(SharedData() / "7scenes-redkitchen", Split::kAll);
  EXPECT_EQ(MakeSequences(all, 1, 1).size(), 600u);
  // seq-01: 450 frames, seq-02: 150 frames.
  EXPECT_EQ(MakeSequences(all, 10, 1).size(), (450u - 9) + (150u - 9));
  const std::vector<Window> strided = MakeSequences(all, 10, 5);
  EXPECT_EQ(strided.size(), 89u + 29u);
  for (const Window& window : strided) {
    ASSERT_EQ(window.length, 10);
    const FrameRecord& first = all.frames[window.first];
    EXPECT_EQ(first.frame_number % 5, 0);
    for (int k = 1; k < window.length; ++k) {
      const FrameRecord& frame = all.frames[window.first + k];
      ASSERT_EQ(frame.recording, first.recording);
      ASSERT_EQ(frame.frame_number, first.frame_number + k);
    }
  }
  EXPECT_EQ(MakeSequences(all, 151, 1).size(), 450u - 150) << "seq-02 is too short for 151";
  EXPECT_THROW(MakeSequences(all, 0, 1), std::invalid_argument);
  EXPECT_THROW(MakeSequences(all, 5, 0), std::invalid_argument);

  LoadOptions labels_only;
  labels_only.require_images = false;
  const Dataset kings =
      LoadDataset(SharedData() / "cambridge-labels" / "KingsCollege", Split::kTrain, DatasetFormat::kAuto, labels_only);
  // Recordings of 261, 489, 142, 249 and 79 frames.
  EXPECT_EQ(MakeSequences(kings, 20, 1).size(), size_t(242 + 470 + 123 + 230 + 60));
  for (const Window& window : MakeSequences(kings, 20, 3)) {
    ASSERT_EQ(kings.frames[window.first].recording, kings.frames[window.first + 19].recording);
  }
}

// ---- Bad items: broken copies of real frames ----

// Copies redkitchen seq-01 frames 0..count-1 (image and pose) into a 7-Scenes folder.
void CopyKitchenFrames(const ScratchDir& dir, int count) {
  dir.Write("TrainSplit.txt", "sequence1\n");
  const fs::path from = SharedData() / "7scenes-redkitchen" / "seq-01";
  for (int i = 0; i < count; ++i) {
    char stem[32];
    std::snprintf(stem, sizeof(stem), "frame-%06d", i);
    for (const char* suffix : {".color.jpg", ".pose.txt"}) {
      dir.Write("seq-01/" + std::string(stem) + suffix, ReadBytes(from / (std::string(stem) + suffix)));
    }
  }
}

fs::path KitchenFrame(const ScratchDir& dir, int i, const char* suffix) {
  char name[48];
  std::snprintf(name, sizeof(name), "frame-%06d%s", i, suffix);
  return dir.path() / "seq-01" / name;
}

// 10 real frames, six of them broken in six ways, plus an image without a pose.
void BreakKitchenFrames(const ScratchDir& dir) {
  CopyKitchenFrames(dir, 10);
  fs::remove(KitchenFrame(dir, 1, ".color.jpg"));
  dir.Write("seq-01/frame-000002.color.jpg", "");
  const std::string jpeg = ReadBytes(KitchenFrame(dir, 3, ".color.jpg"));
  dir.Write("seq-01/frame-000003.color.jpg", jpeg.substr(0, jpeg.size() / 2));
  dir.Write("seq-01/frame-000004.color.jpg", "these bytes are not an image");
  dir.Write("seq-01/frame-000005.pose.txt", "1 0 0 0\n0 1 0 0\n0 0 1\n0 0 0 1\n");
  dir.Write("seq-01/frame-000008.pose.txt", "1 0 0 0\n0 1 0 0\n0 0 1 0\n");
  dir.Write("seq-01/frame-000012.color.jpg", jpeg);
}

TEST(DatasetBadItemsTest, SevenScenesErrorNamesEveryBadItem) {
  ScratchDir dir;
  BreakKitchenFrames(dir);
  const std::string error = ErrorOf([&] { LoadDataset(dir.path(), Split::kTrain); });
  EXPECT_NE(error.find("7 bad items in the train split"), std::string::npos) << error;
  EXPECT_NE(error.find("--skip-bad"), std::string::npos) << error;
  const std::string seq = (dir.path() / "seq-01").string() + "/";
  const std::string frame3 = ReadBytes(SharedData() / "7scenes-redkitchen" / "seq-01" / "frame-000003.color.jpg");
  for (const std::string& expected : std::vector<std::string>{
           seq + "frame-000001.pose.txt: no image beside it: neither " + seq + "frame-000001.color.png nor .color.jpg",
           seq + "frame-000002.pose.txt: image " + seq + "frame-000002.color.jpg is empty (0 bytes)",
           seq + "frame-000003.pose.txt: image " + seq + "frame-000003.color.jpg (" +
               std::to_string(frame3.size() / 2) + " bytes) is a JPEG without its end-of-image marker (truncated)",
           seq + "frame-000004.pose.txt: image " + seq +
               "frame-000004.color.jpg (28 bytes) is not an image file OpenCV reads",
           seq + "frame-000005.pose.txt:3: expected 4 numbers in row 3, found 3",
           seq + "frame-000008.pose.txt: expected 4 rows of a 4x4 pose matrix, found 3",
           seq + "frame-000012.color.jpg: frame image without its pose file frame-000012.pose.txt",
       }) {
    EXPECT_NE(error.find(expected), std::string::npos) << "missing: " << expected << "\nin:\n" << error;
  }
}

TEST(DatasetBadItemsTest, SevenScenesSkipBadKeepsTheRestWithTheirOwnLabels) {
  ScratchDir dir;
  BreakKitchenFrames(dir);
  LoadOptions skip;
  skip.skip_bad = true;
  const Dataset dataset = LoadDataset(dir.path(), Split::kTrain, DatasetFormat::kAuto, skip);
  std::vector<int64_t> numbers;
  for (const FrameRecord& frame : dataset.frames) numbers.push_back(frame.frame_number);
  EXPECT_EQ(numbers, (std::vector<int64_t>{0, 6, 7, 9}));
  ASSERT_EQ(dataset.skipped.size(), 7u);
  int kinds[kBadItemKinds] = {};
  for (const BadItem& item : dataset.skipped) ++kinds[static_cast<int>(item.kind)];
  EXPECT_EQ(kinds[int(BadItemKind::kBadLabel)], 2);
  EXPECT_EQ(kinds[int(BadItemKind::kMissingImage)], 1);
  EXPECT_EQ(kinds[int(BadItemKind::kEmptyImage)], 1);
  EXPECT_EQ(kinds[int(BadItemKind::kCorruptImage)], 2);
  EXPECT_EQ(kinds[int(BadItemKind::kUnlabelledImage)], 1);
  const std::string report = SkippedReport(dataset);
  EXPECT_NE(report.find("skipped 7 of 11 items of " + dir.path().string() +
                        " (train split): 2 bad labels, 1 missing image, 1 empty image, 2 corrupt images, 1 "
                        "unlabelled image"),
            std::string::npos)
      << report;
  EXPECT_NE(report.find("bad label: " + KitchenFrame(dir, 5, ".pose.txt").string() + ":3"), std::string::npos)
      << report;

  // Each frame kept has the image and the label of its own number.
  const Dataset kitchen = LoadDataset(SharedData() / "7scenes-redkitchen", Split::kTrain);
  for (const FrameRecord& frame : dataset.frames) {
    EXPECT_EQ(frame.image, KitchenFrame(dir, int(frame.frame_number), ".color.jpg"));
    const FrameRecord& truth = kitchen.frames.at(size_t(frame.frame_number));
    EXPECT_EQ(frame.pose.position, truth.pose.position);
    EXPECT_EQ(frame.pose.orientation.coeffs(), truth.pose.orientation.coeffs());
  }
  // Sequences never bridge the frames left out: 0 | 6 7 | 9.
  EXPECT_EQ(dataset.frames[0].segment, 0);
  EXPECT_EQ(dataset.frames[1].segment, 1);
  EXPECT_EQ(dataset.frames[2].segment, 1);
  EXPECT_EQ(dataset.frames[3].segment, 2);
  const std::vector<Window> pairs = MakeSequences(dataset, 2, 1);
  ASSERT_EQ(pairs.size(), 1u);
  EXPECT_EQ(dataset.frames[pairs[0].first].frame_number, 6);
}

TEST(DatasetBadItemsTest, SkipBadDecodesEveryImage) {
  // A PNG damaged inside (its IDAT chunk's CRC no longer matches): header and IEND are intact,
  // so only decoding finds it; skip_bad decodes while loading.
  ScratchDir dir;
  const fs::path from = SharedData() / "7scenes-format-sample" / "seq-01";
  for (int i = 150; i < 155; ++i) {
    for (const char* suffix : {".color.png", ".pose.txt"}) {
      const std::string name = "frame-000" + std::to_string(i) + suffix;
      dir.Write("seq-01/" + name, ReadBytes(from / name));
    }
  }
  std::string png = RealPng();
  const size_t idat = png.find("IDAT");
  ASSERT_NE(idat, std::string::npos);
  for (size_t i = idat + 100; i < idat + 200; ++i) png[i] = static_cast<char>(png[i] ^ 0x5A);
  dir.Write("seq-01/frame-000152.color.png", png);

  EXPECT_EQ(LoadDataset(dir.path(), Split::kAll).frames.size(), 5u) << "found by decoding only";
  LoadOptions skip;
  skip.skip_bad = true;
  const Dataset dataset = LoadDataset(dir.path(), Split::kAll, DatasetFormat::kAuto, skip);
  EXPECT_EQ(dataset.frames.size(), 4u);
  ASSERT_EQ(dataset.skipped.size(), 1u);
  EXPECT_EQ(dataset.skipped[0].kind, BadItemKind::kCorruptImage);
  EXPECT_NE(dataset.skipped[0].message.find("frame-000152.color.png (" + std::to_string(png.size()) +
                                            " bytes) does not decode"),
            std::string::npos)
      << dataset.skipped[0].message;
}

TEST(DatasetBadItemsTest, CambridgeLinesAndImages) {
  ScratchDir dir;
  const std::string header = "Visual Landmark Dataset V1\nImageFile, Camera Position [X Y Z W P Q R]\n\n";
  for (int i = 1; i <= 8; ++i) dir.Write("seq1/frame0000" + std::to_string(i) + ".png", RealJpeg());
  dir.Write("seq1/frame00006.png", "");
  dir.Write("dataset_train.txt", header +
                                     "seq1/frame00001.png 1 2 3 1 0 0 0\n"    // 4: good
                                     "seq1/frame00002.png 1 2 3 1 0 0\n"      // 5: 7 fields
                                     "seq1/frame00003.png 1 2 3 0.5 0 0 0\n"  // 6: not unit
                                     "seq1/frame00004.png 1 nan 3 1 0 0 0\n"  // 7: nan
                                     "seq1/frame00005.png 1 2 3 1 0 0 0\n"    // 8: duplicate ...
                                     "seq1/frame00005.png 4 5 6 1 0 0 0\n"    // 9: ... of line 8
                                     "seq1/frame00006.png 1 2 3 1 0 0 0\n"    // 10: empty image
                                     "seq1/frame00007.png 7 8 9 0 1 0 0\n"    // 11: good
                                     "seq1/frame00009.png 1 2 3 1 0 0 0\n"    // 12: missing image
                                     "seq1/frame00008.png 1 2 3 1 0 0 0\n");  // 13: good
  const std::string file = (dir.path() / "dataset_train.txt").string();
  const std::string error = ErrorOf([&] { LoadDataset(dir.path(), Split::kTrain); });
  EXPECT_NE(error.find("7 bad items"), std::string::npos) << error;
  for (const std::string& expected : std::vector<std::string>{
           file + ":5: expected 'seqN/frameNNNNN.png X Y Z W P Q R' (8 fields), found 7 fields",
           file + ":6: quaternion has norm 0.5, expected 1",
           file + ":7: Y: 'nan' is not a finite number",
           file + ":8: frames " + (dir.path() / "seq1/frame00005.png").string(),
           file + ":9: frames ",
           "have the same recording 'seq1' and frame number 5",
           file + ":10: image " + (dir.path() / "seq1/frame00006.png").string() + " is empty (0 bytes)",
           file + ":12: image " + (dir.path() / "seq1/frame00009.png").string() + " does not exist",
       }) {
    EXPECT_NE(error.find(expected), std::string::npos) << "missing: " << expected << "\nin:\n" << error;
  }
  LoadOptions skip;
  skip.skip_bad = true;
  const Dataset dataset = LoadDataset(dir.path(), Split::kTrain, DatasetFormat::kAuto, skip);
  ASSERT_EQ(dataset.frames.size(), 3u);
  EXPECT_EQ(dataset.skipped.size(), 7u);
  EXPECT_EQ(dataset.frames[1].frame_number, 7);
  EXPECT_DOUBLE_EQ(dataset.frames[1].pose.position.x(), 7);
  EXPECT_NE(SkippedReport(dataset).find(": 3 bad labels, 1 missing image, 1 empty image, 2 duplicate frames"),
            std::string::npos)
      << SkippedReport(dataset);
  // Labels only: the images are not looked at, the bad lines still are.
  LoadOptions labels_only;
  labels_only.require_images = false;
  labels_only.skip_bad = true;
  EXPECT_EQ(LoadDataset(dir.path(), Split::kTrain, DatasetFormat::kAuto, labels_only).skipped.size(), 5u);
}

// A JPEG with 2000 bytes cut from its middle keeps its start and end markers, and OpenCV
// returns a picture for it (grey below the cut) with only a libjpeg warning on stderr: with
// skip_bad it is a corrupt image, named with libjpeg's message.
TEST(DatasetBadItemsTest, AJpegWithADamagedMiddleIsCorrupt) {
  ScratchDir dir;
  const std::string jpeg = RealJpeg();
  const std::string damaged = jpeg.substr(0, jpeg.size() / 2) + jpeg.substr(jpeg.size() / 2 + 2000);
  dir.Write("a/0001.jpg", jpeg);
  dir.Write("a/0002.jpg", damaged);
  dir.Write("a/0003.jpg", jpeg);
  ASSERT_FALSE(cv::imread((dir.path() / "a/0002.jpg").string(), cv::IMREAD_COLOR).empty())
      << "OpenCV no longer decodes the damaged JPEG: the case this test guards is gone";
  dir.Write("poses.txt", "a/0001.jpg 1 2 3 1 0 0 0\na/0002.jpg 1 2 3 1 0 0 0\na/0003.jpg 1 2 3 1 0 0 0\n");
  LoadOptions skip;
  skip.skip_bad = true;
  const Dataset dataset = LoadDataset(dir.path(), Split::kAll, DatasetFormat::kAuto, skip);
  ASSERT_EQ(dataset.frames.size(), 2u);
  ASSERT_EQ(dataset.skipped.size(), 1u);
  EXPECT_EQ(dataset.skipped[0].kind, BadItemKind::kCorruptImage);
  EXPECT_NE(dataset.skipped[0].message.find((dir.path() / "poses.txt").string() + ":2: image " +
                                            (dir.path() / "a/0002.jpg").string()),
            std::string::npos)
      << dataset.skipped[0].message;
  EXPECT_NE(dataset.skipped[0].message.find("does not decode cleanly (libjpeg: Corrupt JPEG data"), std::string::npos)
      << dataset.skipped[0].message;
}

TEST(DatasetBadItemsTest, PoseListLinesAndImages) {
  ScratchDir dir;
  for (const char* image : {"a/0001.jpg", "a/0002.jpg", "a/0003.jpg", "a/0004.jpg"}) dir.Write(image, RealJpeg());
  const std::string jpeg = RealJpeg();
  dir.Write("a/0003.jpg", jpeg.substr(0, jpeg.size() - 10));
  dir.Write("poses.txt",
            "# image x y z qw qx qy qz\n"
            "a/0001.jpg 1 2 3 1 0 0 0\n"
            "a/0002.jpg 1 2 3 1 0 0 zero\n"
            "a/0003.jpg 1 2 3 1 0 0 0\n"
            "a/0004.jpg 1 2 3 1 0 0 0\n"
            "a/0005.jpg 1 2 3 1 0 0 0\n"
            "just-a-name\n");
  const std::string file = (dir.path() / "poses.txt").string();
  const std::string error = ErrorOf([&] { LoadDataset(dir.path(), Split::kAll); });
  for (const std::string& expected : std::vector<std::string>{
           file + ":3: quaternion z: 'zero' is not a finite number",
           file + ":4: image " + (dir.path() / "a/0003.jpg").string() + " (" + std::to_string(jpeg.size() - 10) +
               " bytes) is a JPEG without its end-of-image marker (truncated)",
           file + ":6: image " + (dir.path() / "a/0005.jpg").string() + " does not exist",
           file + ":7: expected 'image x y z qw qx qy qz [depth]' (8 or 9 fields), found 1 fields",
       }) {
    EXPECT_NE(error.find(expected), std::string::npos) << "missing: " << expected << "\nin:\n" << error;
  }
  LoadOptions skip;
  skip.skip_bad = true;
  const Dataset dataset = LoadDataset(dir.path(), Split::kAll, DatasetFormat::kAuto, skip);
  ASSERT_EQ(dataset.frames.size(), 2u);
  EXPECT_EQ(dataset.frames[0].frame_number, 1);
  EXPECT_EQ(dataset.frames[1].frame_number, 4);
  EXPECT_EQ(dataset.frames[1].segment, 1) << "frames 2 and 3 were left out between them";
  // Every frame bad: an error even with skip_bad.
  dir.Write("poses.txt", "a/0009.jpg 1 2 3 1 0 0 0\n");
  EXPECT_NE(ErrorOf([&] {
              LoadDataset(dir.path(), Split::kAll, DatasetFormat::kAuto, skip);
            }).find("the all split holds no frames (all 1 were bad)"),
            std::string::npos);
}

}  // namespace
}  // namespace kestrel::data
