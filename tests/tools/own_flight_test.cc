// Your own flight through the command line (docs/datasets.md, "From your own flight"):
// `kestrel import colmap` on a model written here, `kestrel stream` of the redkitchen test frames
// replayed by kestrel-fw-sim frame for frame as `kestrel compare` runs the int8 runtime, and
// `kestrel run --jsonl`.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "tests/support/command.h"

namespace kestrel {
namespace {

using test_support::BinaryPath;
using test_support::RunCommand;
using test_support::RunKestrel;
using test_support::ScratchDir;

std::string RedKitchen() {
  const char* shared = std::getenv("KESTREL_SHARED_DATA");
  return std::string(shared != nullptr ? shared : "../shared/data") + "/7scenes-redkitchen";
}

std::vector<std::string> Split(const std::string& line, char separator) {
  std::vector<std::string> fields;
  std::istringstream in(line);
  for (std::string field; std::getline(in, field, separator);) fields.push_back(field);
  return fields;
}

TEST(OwnFlight, FirmwareSimOnTheStreamGivesTheRuntimePosesOfCompare) {
  ScratchDir dir;
  const std::string run = dir.File("run"), model = dir.File("model.kestrel"), stream = dir.File("test.kstream");
  const auto trained = RunKestrel(dir, "train --data '" + RedKitchen() + "' --out '" + run +
                                           "' --width 0.25 --input-size 64 --batch 2 --epochs 1 --max-steps 2"
                                           " --eval-every 0 --threads 2 --workers 1 --head fc --fc-features 64");
  ASSERT_EQ(trained.exit_code, 0) << trained.err;
  const auto exported = RunKestrel(dir, "export --checkpoint '" + run + "' --calib-data '" + RedKitchen() +
                                            "' --out '" + model + "' --calib-frames 8 --golden 0 --threads 2 --json");
  ASSERT_EQ(exported.exit_code, 0) << exported.err;

  constexpr int kFrames = 6;
  const auto compared = RunKestrel(dir, "compare --model '" + model + "' --data '" + RedKitchen() + "' --frames " +
                                            std::to_string(kFrames) + " --threads 2 --json");
  ASSERT_EQ(compared.exit_code, 0) << compared.err;
  const nlohmann::json poses = compared.json().at("int_poses");
  ASSERT_EQ(poses.size(), size_t(kFrames));

  const auto streamed = RunKestrel(dir, "stream --data '" + RedKitchen() + "' --split test --out '" + stream +
                                            "' --max-frames " + std::to_string(kFrames) + " --rate 30 --json");
  ASSERT_EQ(streamed.exit_code, 0) << streamed.err;
  const nlohmann::json s = streamed.json();
  EXPECT_EQ(s.at("frames"), kFrames);
  EXPECT_EQ(s.at("width"), 640);
  EXPECT_EQ(s.at("fx"), 585.0);  // from redkitchen's camera-intrinsics.txt
  EXPECT_EQ(s.at("bytes").get<int64_t>(), 96 + kFrames * (72 + 1920 * 480));

  const std::string csv = dir.File("fw.csv");
  const auto replayed = RunCommand(dir, "'" + BinaryPath("kestrel-fw-sim") + "' --model '" + model + "' --stream '" +
                                            stream + "' --csv '" + csv + "' --quiet");
  ASSERT_EQ(replayed.exit_code, 0) << replayed.err << replayed.out;
  std::ifstream rows(csv);
  std::string line;
  std::getline(rows, line);
  const std::vector<std::string> header = Split(line, ',');
  const auto column = [&header](const std::string& name) {
    return size_t(std::find(header.begin(), header.end(), name) - header.begin());
  };
  int frame = 0;
  while (std::getline(rows, line)) {
    const std::vector<std::string> f = Split(line, ',');
    ASSERT_LT(frame, kFrames);
    ASSERT_EQ(f.at(column("status")), "ok") << line;
    const nlohmann::json& want = poses[size_t(frame)];
    // Bit for bit: the seven integers the runtime wrote.
    const char* raw[] = {"raw_x", "raw_y", "raw_z", "raw_qw", "raw_qx", "raw_qy", "raw_qz"};
    for (int k = 0; k < 7; ++k) {
      EXPECT_EQ(std::stoll(f.at(column(raw[k]))), want.at("raw")[size_t(k)].get<int64_t>())
          << raw[k] << " frame " << frame;
    }
    for (int k = 0; k < 3; ++k) {
      EXPECT_NEAR(std::stod(f.at(column(std::string(1, "xyz"[k])))), want.at("position")[size_t(k)].get<double>(), 1e-6)
          << "frame " << frame;
    }
    EXPECT_FALSE(f.at(column("position_error_m")).empty()) << "the stream carries the ground truth";
    ++frame;
  }
  EXPECT_EQ(frame, kFrames);
}

TEST(OwnFlight, ImportColmapCommandWritesADatasetTrainReads) {
  ScratchDir dir;
  // Three redkitchen frames with identity rotation: centres (0, 0, 0), (1, 0, 0), (0, 2, 0) at
  // scale 1; t = -R c.
  dir.Write("model/cameras.txt", "# CAMERA_ID MODEL WIDTH HEIGHT PARAMS\n1 SIMPLE_RADIAL 640 480 585 320 240 0.01\n");
  dir.Write("model/images.txt",
            "# IMAGE_ID QW QX QY QZ TX TY TZ CAMERA_ID NAME\n"
            "1 1 0 0 0 0 0 0 1 seq-01/frame-000000.color.jpg\n\n"
            "2 1 0 0 0 -1 0 0 1 seq-01/frame-000001.color.jpg\n\n"
            "3 1 0 0 0 0 -2 0 1 seq-02/frame-000000.color.jpg\n\n");
  const std::string out = dir.File("out");
  const auto imported = RunKestrel(dir, "import colmap --model '" + dir.File("model") + "' --images '" + RedKitchen() +
                                            "' --out '" + out + "' --scale 0.5 --test-folders seq-02 --json");
  ASSERT_EQ(imported.exit_code, 0) << imported.err;
  const nlohmann::json j = imported.json();
  EXPECT_EQ(j.at("format"), "text");
  EXPECT_EQ(j.at("train_frames"), 2);
  EXPECT_EQ(j.at("test_frames"), 1);
  EXPECT_EQ(j.at("similarity").at("scale"), 0.5);
  const std::string test_list = test_support::ReadText(out + "/poses_test.txt");
  EXPECT_NE(test_list.find("seq-02/frame-000000.color.jpg 0 1 0 1 0 0 0"), std::string::npos) << test_list;
  const nlohmann::json cameras = nlohmann::json::parse(test_support::ReadText(out + "/cameras.json"));
  EXPECT_EQ(cameras.at("cameras")[0].at("model"), "SIMPLE_RADIAL");
  EXPECT_EQ(cameras.at("cameras")[0].at("fy"), 585.0);

  // Its two recordings as one stream: one missing frame period between them, so kestrel-fw-sim
  // resets the head there, as training and compare do.
  const std::string model = dir.File("tiny.kestrel"), stream = dir.File("all.kstream");
  ASSERT_EQ(RunKestrel(dir, "testmodel --arch tiny --head fc --input 48 --out '" + model + "'").exit_code, 0);
  const auto streamed = RunKestrel(dir, "stream --data '" + out + "' --split all --out '" + stream + "' --json");
  ASSERT_EQ(streamed.exit_code, 0) << streamed.err;
  EXPECT_EQ(streamed.json().at("intrinsics_from"), out + "/cameras.json");
  const auto replayed = RunCommand(
      dir, "'" + BinaryPath("kestrel-fw-sim") + "' --model '" + model + "' --stream '" + stream + "' --json");
  ASSERT_EQ(replayed.exit_code, 0) << replayed.err;
  EXPECT_EQ(replayed.json().at("frames"), 3);
  EXPECT_EQ(replayed.json().at("frames_missing"), 1);
  EXPECT_EQ(replayed.json().at("resets_gap"), 1);

  // A bad row is named by file and line, and fails the command unless --skip-bad.
  dir.Write("model/images.txt", "1 1 0 0 0 0 0 0 1 seq-01/frame-000000.color.jpg\n\n2 1 0 0 0 -1 0 0 9 x.jpg\n\n");
  const auto bad = RunKestrel(
      dir, "import colmap --model '" + dir.File("model") + "' --images '" + RedKitchen() + "' --out '" + out + "'");
  EXPECT_NE(bad.exit_code, 0);
  EXPECT_NE(bad.err.find("images.txt:3: image 2 ('x.jpg'): camera 9 is not in the model's cameras"), std::string::npos)
      << bad.err;
  const auto skipped = RunKestrel(dir, "import colmap --model '" + dir.File("model") + "' --images '" + RedKitchen() +
                                           "' --out '" + out + "' --skip-bad");
  EXPECT_EQ(skipped.exit_code, 0) << skipped.err;
  EXPECT_NE(skipped.err.find("left out 1 bad row"), std::string::npos) << skipped.err;

  const auto help = RunKestrel(dir, "import colmap --help");
  EXPECT_NE(help.out.find("--reference"), std::string::npos);
}

TEST(OwnFlight, RunJsonlPrintsOneLinePerFrame) {
  ScratchDir dir;
  const std::string model = dir.File("tiny.kestrel");
  ASSERT_EQ(RunKestrel(dir, "testmodel --arch tiny --head fc --input 48 --out '" + model + "'").exit_code, 0);
  std::string images;
  for (int i = 0; i < 3; ++i) images += " '" + RedKitchen() + "/seq-02/frame-00000" + std::to_string(i) + ".color.jpg'";
  const auto ran = RunKestrel(dir, "run '" + model + "'" + images + " --jsonl");
  ASSERT_EQ(ran.exit_code, 0) << ran.err;
  const std::vector<std::string> lines = Split(ran.out, '\n');
  ASSERT_EQ(lines.size(), 3u) << ran.out;
  double previous = -1;
  for (size_t i = 0; i < lines.size(); ++i) {
    const nlohmann::json j = nlohmann::json::parse(lines[i]);
    EXPECT_EQ(j.at("frame"), i);
    EXPECT_EQ(j.at("position").size(), 3u);
    EXPECT_EQ(j.at("orientation").size(), 4u);
    EXPECT_GT(j.at("latency_ms").get<double>(), 0);
    EXPECT_GT(j.at("timestamp_s").get<double>(), previous);
    previous = j.at("timestamp_s");
  }
}

}  // namespace
}  // namespace kestrel
