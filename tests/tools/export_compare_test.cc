// The verification chain on real frames through the command line: a tiny model trained for a
// few steps on 7-Scenes frames, exported to int8 with golden vectors, then `kestrel compare` on
// 20 test frames must find 0 values that differ between the runtime and the integer reference.
#include <gtest/gtest.h>

#include <filesystem>
#include <string>

#include "tests/support/command.h"

namespace kestrel {
namespace {

using test_support::RunKestrel;
using test_support::ScratchDir;

std::string RedKitchen() {
  const char* shared = std::getenv("KESTREL_SHARED_DATA");
  return std::string(shared != nullptr ? shared : "../shared/data") + "/7scenes-redkitchen";
}

struct Head {
  const char* name;
  const char* train_flags;
};

class ExportCompare : public testing::TestWithParam<Head> {};

TEST_P(ExportCompare, TrainedModelIsBitExactOnRealFrames) {
  ScratchDir dir;
  const std::string run = dir.File("run"), model = dir.File("model.kestrel");
  const auto trained =
      RunKestrel(dir, "train --data '" + RedKitchen() + "' --out '" + run +
                          "' --width 0.25 --input-size 64 --batch 2 --epochs 1 --max-steps 4 --eval-every 0 --threads 2"
                          " --workers 1 " +
                          GetParam().train_flags);
  ASSERT_EQ(trained.exit_code, 0) << trained.err;

  const auto exported = RunKestrel(dir, "export --checkpoint '" + run + "' --calib-data '" + RedKitchen() +
                                            "' --out '" + model + "' --calib-frames 24 --golden 4 --json");
  ASSERT_EQ(exported.exit_code, 0) << exported.err;
  const auto e = exported.json();
  EXPECT_EQ(e.at("golden_frames"), 4);
  EXPECT_EQ(e.at("clamped_biases"), 0);
  EXPECT_GE(e.at("calibration_frames").get<int>(), 24);
  EXPECT_TRUE(std::filesystem::exists(dir.File("model.golden")));

  const auto compared =
      RunKestrel(dir, "compare --model '" + model + "' --data '" + RedKitchen() + "' --frames 20 --json");
  ASSERT_EQ(compared.exit_code, 0) << compared.err;
  const auto c = compared.json();
  EXPECT_EQ(c.at("frames"), 20);
  EXPECT_EQ(c.at("mismatched_values"), 0);
  EXPECT_EQ(c.at("max_abs_diff_lsb"), 0);
  EXPECT_GT(c.at("layers").size(), 60u);  // every conv, pool, concat and head tensor
  EXPECT_GT(c.at("compared_values").get<int64_t>(), 1000000);
  for (const char* key :
       {"float_vs_int_position_m_median", "float_vs_int_orientation_deg_median", "float_median_position_m",
        "int_median_position_m", "float_median_orientation_deg", "int_median_orientation_deg"}) {
    EXPECT_TRUE(c.contains(key)) << key;
  }
  // The int8 network tracks the float one closely even untrained: within 5 cm.
  EXPECT_LT(c.at("float_vs_int_position_m_median").get<double>(), 0.05);
}

INSTANTIATE_TEST_SUITE_P(Heads, ExportCompare,
                         testing::Values(Head{"lstm", "--head lstm --sequence-length 3 --augment-rotation 20"},
                                         Head{"fc_crop", "--head fc --fc-features 64 --input-mode crop"}),
                         [](const testing::TestParamInfo<Head>& info) { return std::string(info.param.name); });

TEST(ExportCompare, CompareFailsOnAModelWithoutItsCheckpoint) {
  ScratchDir dir;
  const std::string model = dir.File("test.kestrel");
  ASSERT_EQ(RunKestrel(dir, "testmodel --arch tiny --head fc --input 48 --out '" + model + "'").exit_code, 0);
  const auto compared = RunKestrel(dir, "compare --model '" + model + "' --data '" + RedKitchen() + "' --frames 2");
  EXPECT_NE(compared.exit_code, 0);
  EXPECT_NE(compared.err.find("checkpoint"), std::string::npos) << compared.err;
}

}  // namespace
}  // namespace kestrel
