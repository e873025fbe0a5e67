// Dataset loaders on the real files in ../shared/data and on broken copies of their formats.
#include "trainer/data/dataset.h"

#include <gtest/gtest.h>

#include <map>
#include <set>
#include <stdexcept>
#include <string>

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
    if (images) dir.Write(std::string(stem) + ".color.png", "not decoded by the loader");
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
    ScratchDir dir;
    WriteSevenScenes(dir, 2);
    dir.Write("TrainSplit.txt", "sequence1\nsequence3\n");
    EXPECT_NE(ErrorOf([&] { LoadDataset(dir.path(), Split::kTrain); }).find("seq-03 does not exist"),
              std::string::npos);
  }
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
    dir.Write(image, "x");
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
  dir.Write("flight3/a.png", "x");
  const std::string missing = ErrorOf([&] { LoadDataset(dir.path(), Split::kTest); });
  EXPECT_NE(missing.find("poses_test.txt:2: image " + (dir.path() / "flight3" / "b.png").string() + " does not exist"),
            std::string::npos)
      << missing;
  dir.Write("flight3/b.png", "x");
  const Dataset test = LoadDataset(dir.path(), Split::kTest);
  EXPECT_EQ(test.frames[0].frame_number, 0) << "no digits in the name: the line's place";
  EXPECT_EQ(test.frames[1].frame_number, 1);
  EXPECT_EQ(LoadDataset(dir.path(), Split::kAll).frames.size(), 6u) << "no poses.txt: train and test";

  dir.Write("poses_test.txt", "flight3/a.png 1 2 3 1 0 0 0 9\n");
  EXPECT_NE(ErrorOf([&] { LoadDataset(dir.path(), Split::kTest); }).find("poses_test.txt:1: expected 'image x y z"),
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

}  // namespace
}  // namespace kestrel::data
