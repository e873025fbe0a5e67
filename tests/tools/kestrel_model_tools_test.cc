// `kestrel testmodel`, `kestrel inspect` and `kestrel run` as a user runs them: the full
// GoogLeNet + LSTM model's figures, broken files, and poses on real frames.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>

#include "kestrel/schema/kestrel_model_generated.h"
#include "tests/support/command.h"

namespace kestrel {
namespace {

using test_support::CommandResult;
using test_support::ReadText;
using test_support::RunKestrel;
using test_support::ScratchDir;

nlohmann::json InspectJson(const ScratchDir& dir, const std::string& model, int expected_exit = 0) {
  const CommandResult r = RunKestrel(dir, "inspect --json '" + model + "'");
  EXPECT_EQ(r.exit_code, expected_exit) << r.err;
  return nlohmann::json::parse(r.out);
}

TEST(KestrelInspect, FullGoogLeNetWithLstmHead) {
  const ScratchDir dir;
  const std::string model = dir.File("googlenet_lstm.kestrel");
  const CommandResult made =
      RunKestrel(dir, "testmodel --arch googlenet --head lstm --input 224 --out '" + model + "'");
  ASSERT_EQ(made.exit_code, 0) << made.err;
  const nlohmann::json j = InspectJson(dir, model);
  const double macs = j.at("macs").get<double>();
  EXPECT_NEAR(macs, 1.50e9, 0.01 * 1.50e9);
  const double arena = j.at("arena_bytes").get<double>();
  const double lower_bound = j.at("arena_lower_bound_bytes").get<double>();
  EXPECT_GT(lower_bound, 0);
  EXPECT_LE(arena, 1.25 * lower_bound);
  EXPECT_TRUE(j.at("crc_ok").get<bool>());
  EXPECT_GT(j.at("params").get<int64_t>(), 5000000);
  EXPECT_GE(j.at("weight_bytes").get<int64_t>(), j.at("params").get<int64_t>());
  EXPECT_EQ(j.at("head").get<std::string>(), "lstm");
  EXPECT_EQ(j.at("ops").size(), j.at("operators").get<size_t>());
  int cells = 0;
  for (const auto& op : j.at("ops")) cells += op.at("type") == "LstmCell" ? 1 : 0;
  EXPECT_EQ(cells, 2);
}

TEST(KestrelInspect, ShowsTheResampleRuleAndItsFormat) {
  const ScratchDir dir;
  for (const std::string rule : {"bilinear", "area"}) {
    const std::string model = dir.File(rule + ".kestrel");
    const CommandResult made =
        RunKestrel(dir, "testmodel --arch tiny --head fc --input 32 --fc-units 32 --input-resample " + rule +
                            " --out '" + model + "'");
    ASSERT_EQ(made.exit_code, 0) << made.err;
    const nlohmann::json j = InspectJson(dir, model);
    EXPECT_EQ(j.at("input").at("resample"), rule == "area" ? "AREA_WHEN_REDUCING" : "BILINEAR");
    EXPECT_EQ(j.at("format_version"), 3);
    EXPECT_EQ(j.at("integrity"), "whole file");
    EXPECT_TRUE(j.at("file_crc_ok").get<bool>());
    EXPECT_EQ(j.at("file_crc_stored"), j.at("file_crc_computed"));
    const CommandResult text = RunKestrel(dir, "inspect '" + model + "'");
    EXPECT_NE(text.out.find(rule == "area" ? "resample AREA_WHEN_REDUCING" : "resample BILINEAR"), std::string::npos)
        << text.out;
  }
}

TEST(KestrelInspect, BrokenFilesFail) {
  const ScratchDir dir;
  const std::string model = dir.File("tiny.kestrel");
  ASSERT_EQ(RunKestrel(dir, "testmodel --arch tiny --head fc --input 32 --fc-units 32 --out '" + model + "'").exit_code,
            0);
  std::string bytes = ReadText(model);

  const std::string truncated = dir.File("truncated.kestrel");
  std::ofstream(truncated, std::ios::binary) << bytes.substr(0, bytes.size() / 2);
  const CommandResult cut = RunKestrel(dir, "inspect '" + truncated + "'");
  EXPECT_NE(cut.exit_code, 0);
  EXPECT_NE(cut.err.find("invalid model"), std::string::npos) << cut.err;

  // One weight byte changed: the file still verifies, the CRC says it is damaged.
  const nlohmann::json good = InspectJson(dir, model);
  EXPECT_TRUE(good.at("crc_ok").get<bool>());
  const auto* weights = fb::GetModel(bytes.data())->buffers()->Get(1)->data();
  const size_t weights_at = size_t(weights->data() - reinterpret_cast<const uint8_t*>(bytes.data()));
  bytes[weights_at] = static_cast<char>(bytes[weights_at] ^ 0x01);
  const std::string corrupt = dir.File("corrupt.kestrel");
  std::ofstream(corrupt, std::ios::binary) << bytes;
  const nlohmann::json bad = InspectJson(dir, corrupt, 2);
  EXPECT_FALSE(bad.at("crc_ok").get<bool>());
  const CommandResult run = RunKestrel(dir, "run '" + corrupt + "' /nonexistent.png");
  EXPECT_NE(run.exit_code, 0);
  EXPECT_NE(run.err.find("corrupt weights"), std::string::npos) << run.err;

  // The lowest bit of the pixel multiplier (outside the weights, and within the 1 the verifier
  // allows between it and the value it derives from the mean, std and input quantization): the
  // file CRC says the model is damaged, the weights' CRC that they are not. A higher bit (one
  // used to pass inspect and turn run's orientation by 22 deg) breaks that derivation as well.
  bytes[weights_at] = static_cast<char>(bytes[weights_at] ^ 0x01);
  const auto* multiplier = fb::GetModel(bytes.data())->input()->pixel_multiplier_q16();
  const size_t multiplier_at =
      size_t(reinterpret_cast<const uint8_t*>(multiplier->data()) - reinterpret_cast<const uint8_t*>(bytes.data()));
  bytes[multiplier_at + 1] = static_cast<char>(bytes[multiplier_at + 1] ^ 0x04);
  const std::string high_bit = dir.File("high_bit.kestrel");
  std::ofstream(high_bit, std::ios::binary) << bytes;
  const CommandResult derived = RunKestrel(dir, "inspect '" + high_bit + "'");
  EXPECT_EQ(derived.exit_code, 2);
  EXPECT_NE(derived.err.find("corrupt model: file CRC-32"), std::string::npos) << derived.err;
  EXPECT_NE(derived.err.find("pixel_multiplier_q16[0] = "), std::string::npos) << derived.err;
  const CommandResult run_high = RunKestrel(dir, "run '" + high_bit + "' /nonexistent.png");
  EXPECT_NE(run_high.err.find("corrupt model"), std::string::npos) << run_high.err;
  bytes[multiplier_at + 1] = static_cast<char>(bytes[multiplier_at + 1] ^ 0x04);
  bytes[multiplier_at] = static_cast<char>(bytes[multiplier_at] ^ 0x01);
  const std::string input_changed = dir.File("input_changed.kestrel");
  std::ofstream(input_changed, std::ios::binary) << bytes;
  const nlohmann::json changed = InspectJson(dir, input_changed, 2);
  EXPECT_TRUE(changed.at("crc_ok").get<bool>());
  EXPECT_FALSE(changed.at("file_crc_ok").get<bool>());
  const CommandResult text = RunKestrel(dir, "inspect '" + input_changed + "'");
  EXPECT_EQ(text.exit_code, 2);
  EXPECT_NE(text.out.find("file CRC-32"), std::string::npos) << text.out;
  EXPECT_NE(text.err.find("corrupt model"), std::string::npos) << text.err;
  const CommandResult refused = RunKestrel(dir, "run '" + input_changed + "' /nonexistent.png");
  EXPECT_NE(refused.exit_code, 0);
  EXPECT_NE(refused.err.find("corrupt model"), std::string::npos) << refused.err;
}

TEST(KestrelRun, PosesOnRealFrames) {
  const ScratchDir dir;
  const char* data = std::getenv("KESTREL_SHARED_DATA");
  ASSERT_NE(data, nullptr);
  const std::string frames = std::string(data) + "/7scenes-redkitchen/seq-01/";
  std::string images;
  for (int i = 0; i < 3; ++i) images += " '" + frames + "frame-00000" + std::to_string(i) + ".color.jpg'";
  const std::string model = dir.File("tiny_lstm.kestrel");
  ASSERT_EQ(RunKestrel(dir, "testmodel --arch tiny --head lstm --input 64 --out '" + model + "'").exit_code, 0);

  const CommandResult window = RunKestrel(dir, "run --json '" + model + "'" + images);
  ASSERT_EQ(window.exit_code, 0) << window.err;
  const nlohmann::json w = nlohmann::json::parse(window.out);
  ASSERT_EQ(w.at("poses").size(), 3u);
  for (const auto& pose : w.at("poses")) {
    double norm = 0;
    for (const double q : pose.at("orientation")) norm += q * q;
    EXPECT_NEAR(std::sqrt(norm), 1.0, 1e-5);
  }
  const CommandResult carried = RunKestrel(dir, "run --json --mode carried '" + model + "'" + images);
  ASSERT_EQ(carried.exit_code, 0) << carried.err;
  const nlohmann::json c = nlohmann::json::parse(carried.out);
  // Both start from zero state on the first frame; the window (5) is not full within 3 frames.
  for (size_t i = 0; i < 3; ++i) EXPECT_EQ(w["poses"][i]["raw"], c["poses"][i]["raw"]) << "frame " << i;
}

}  // namespace
}  // namespace kestrel
