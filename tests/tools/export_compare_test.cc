// The verification chain on real frames through the command line: a tiny model trained for a
// few steps on 7-Scenes frames, exported to int8 with golden vectors, then `kestrel compare` on
// 20 test frames must find 0 values that differ between the runtime and the integer reference.
#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <memory>
#include <string>
#include <vector>

#include "kestrel/schema/kestrel_model_generated.h"
#include "tests/support/command.h"
#include "tests/support/operator_kinds.h"
#include "trainer/model_file/model_builder.h"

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
  // The exporter maps the network with the LSTM head to every operator and pool kind of the schema
  // (docs/adding-an-operator.md); the FC head has no LSTM cell.
  const std::string exported_bytes = test_support::ReadText(model);
  std::vector<std::string> missing = test_support::MissingOperatorKinds(*fb::GetModel(exported_bytes.data()));
  if (std::string(GetParam().name) != "lstm") {
    missing.erase(std::remove(missing.begin(), missing.end(), "LstmCellOptions"), missing.end());
  }
  EXPECT_TRUE(missing.empty()) << "trainer/export/exporter.cc writes no operator of: " << missing.front();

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

  // The runtime preprocesses through the model file's own InputSpec. One flipped bit of a pixel
  // multiplier is refused as a corrupt model; the same change written into the file by a writer
  // (sealed, and without the mean and std the verifier derives the multiplier from) shows from the
  // input tensor on.
  std::string bytes = test_support::ReadText(model);
  const auto* multiplier = fb::GetModel(bytes.data())->input()->pixel_multiplier_q16();
  const size_t at = size_t(reinterpret_cast<const char*>(multiplier->data()) - bytes.data()) + 1;
  bytes[at] = static_cast<char>(bytes[at] ^ 0x04);
  const std::string flipped = dir.File("flipped.kestrel");
  std::ofstream(flipped, std::ios::binary) << bytes;
  const auto refused =
      RunKestrel(dir, "compare --model '" + flipped + "' --data '" + RedKitchen() + "' --frames 2 --json");
  EXPECT_NE(refused.exit_code, 0);
  EXPECT_NE(refused.err.find("corrupt model"), std::string::npos) << refused.err;

  std::unique_ptr<fb::ModelT> written(fb::GetModel(bytes.data())->UnPack());
  written->input->mean.clear();
  written->input->std.clear();
  const std::vector<uint8_t> sealed = model_file::Serialize(*written);
  const std::string rewritten = dir.File("rewritten.kestrel");
  std::ofstream(rewritten, std::ios::binary)
      .write(reinterpret_cast<const char*>(sealed.data()), std::streamsize(sealed.size()));
  const auto differs =
      RunKestrel(dir, "compare --model '" + rewritten + "' --data '" + RedKitchen() + "' --frames 2 --json");
  EXPECT_EQ(differs.exit_code, 2) << differs.err;
  const auto d = differs.json();
  EXPECT_GT(d.at("mismatched_values").get<int64_t>(), 0);
  int64_t input_mismatches = -1;
  for (const auto& layer : d.at("layers")) {
    if (layer.at("name").get<std::string>().find("the model's InputSpec vs the training input") != std::string::npos)
      input_mismatches = layer.at("mismatched_values").get<int64_t>();
  }
  EXPECT_GT(input_mismatches, 0) << "the input tensor is not among the compared layers, or equal";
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
