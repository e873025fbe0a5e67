// The README's main command, `kestrel demo`, made small (a 40 m town, 96 x 72 frames, a 32 x 32
// input, 2 epochs): every step runs and the summary's figures agree with each other where they
// measure the same thing. The network is not expected to localise at this size; the demo's
// accuracy figures are measured at its defaults (docs/demo.md).
#include <gtest/gtest.h>

#include <filesystem>
#include <string>

#include "tests/support/command.h"

namespace kestrel {
namespace {

using test_support::ReadText;
using test_support::RunKestrel;
using test_support::ScratchDir;

TEST(Demo, SmallDemoRunsEveryStepAndItsFiguresAgree) {
  ScratchDir dir;
  const std::string out = dir.File("demo");
  const auto demo = RunKestrel(dir, "demo --out '" + out +
                                        "' --town 40 --image-width 96 --image-height 72 --extra-views 20"
                                        " --input-size 32 --epochs 2 --threads 2 --json");
  ASSERT_EQ(demo.exit_code, 0) << demo.err;
  const nlohmann::json s = demo.json();
  for (const char* file : {"model.kestrel", "model.golden", "summary.md", "summary.json", "trajectory_int8.png",
                           "run/best.pt", "run/log.csv", "scene/test.kstream"}) {
    EXPECT_TRUE(std::filesystem::exists(out + "/" + file)) << file;
  }
  EXPECT_EQ(s, nlohmann::json::parse(ReadText(out + "/summary.json")));

  const nlohmann::json& compare = s.at("compare");
  const int test_frames = s.at("synth").at("test_frames");
  EXPECT_EQ(compare.at("frames"), test_frames);
  EXPECT_GT(compare.at("compared_values").get<long long>(), 0);
  EXPECT_EQ(compare.at("mismatched_values"), 0) << "the runtime differs from the integer reference";

  // kestrel-fw-sim runs the same model on the same frames from the stream: the same poses.
  const nlohmann::json& onboard = s.at("fw_sim");
  EXPECT_EQ(onboard.at("frames"), test_frames);
  EXPECT_EQ(onboard.at("heap_allocations"), 0);
  EXPECT_EQ(onboard.at("deadline_misses"), 0);
  EXPECT_NEAR(onboard.at("position_error_m_median").get<double>(), compare.at("int_median_position_m").get<double>(),
              1e-4);
  EXPECT_NEAR(onboard.at("orientation_error_deg_median").get<double>(),
              compare.at("int_median_orientation_deg").get<double>(), 1e-3);

  // The covariance in the model comes from the runtime's errors on the first test frames: the
  // RMS over all of them is close (same units, same axes).
  const nlohmann::json& stored = s.at("covariance").at("stored");
  const nlohmann::json& all = s.at("covariance").at("int8_test_errors");
  EXPECT_GT(stored.at("frames").get<int>(), test_frames / 2);
  EXPECT_EQ(all.at("frames"), test_frames);
  for (const char* key : {"position_sd_m", "orientation_sd_deg"}) {
    for (int axis = 0; axis < 3; ++axis) {
      const double a = stored.at(key).at(axis), b = all.at(key).at(axis);
      EXPECT_GT(a, 0.0) << key << " " << axis;
      EXPECT_LT(a, 1.5 * b) << key << " " << axis;
      EXPECT_GT(a, b / 1.5) << key << " " << axis;
    }
  }

  EXPECT_EQ(s.at("synth").at("extra_frames"), 20);
  EXPECT_GT(s.at("validation").at("frames").get<int>(), 0);
  EXPECT_EQ(s.at("train").at("epochs"), 2);
  const std::string table = ReadText(out + "/summary.md");
  for (const char* line : {"baseline: nearest_thumbnail", "covariance in model", "int8 RMS error", "bit accuracy"}) {
    EXPECT_NE(table.find(line), std::string::npos) << line << " missing from summary.md:\n" << table;
  }
}

}  // namespace
}  // namespace kestrel
