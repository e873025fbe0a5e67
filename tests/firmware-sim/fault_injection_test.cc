// kestrel-fw-sim's fault injection (issue 7): what each fault must and must not do. Faulty runs
// are compared frame by frame, on the raw integer outputs, with the clean run of the same
// stream.
#include <gtest/gtest.h>

#include <string>

#include "fw_sim_test_support.h"

namespace kestrel::fwsim {
namespace {

using model_file::RandomModelHead;
using testing::RawPose;
using testing::ReadCsv;
using testing::RunFwSim;
using testing::ScratchDir;
using testing::StreamSpec;

using Rows = std::vector<std::map<std::string, std::string>>;

struct Fixture {
  ScratchDir dir;
  std::string model;
  std::string stream;
  int frames;
  explicit Fixture(RandomModelHead head, int frames_ = 40) : frames(frames_) {
    model = dir.File("model.kestrel");
    testing::WriteTinyModel(model, head);
    stream = dir.File("stream.kstream");
    StreamSpec spec;
    spec.frames = frames;
    testing::WriteBytes(stream, testing::StreamBytes(spec));
  }
  // Runs with `extra` options; returns the JSON and fills the CSV rows.
  nlohmann::json Run(const std::string& extra, Rows* rows, int expected_exit = 0) {
    const std::string csv = dir.File("run.csv");
    const auto run = RunFwSim(dir, "--model " + model + " --stream " + stream + " --json --csv " + csv + " " + extra);
    EXPECT_EQ(run.exit_code, expected_exit) << run.err;
    if (rows != nullptr) *rows = ReadCsv(csv);
    return run.json();
  }
};

// Every row that carries a pose has a finite position and a unit quaternion with w >= 0.
void ExpectValidPoses(const Rows& rows) {
  for (const auto& r : rows) {
    if (r.at("status") != "ok") continue;
    double norm = 0;
    for (const char* k : {"qw", "qx", "qy", "qz"}) norm += std::pow(std::stod(r.at(k)), 2);
    EXPECT_NEAR(std::sqrt(norm), 1, 1e-5) << r.at("frame");
    EXPECT_GE(std::stod(r.at("qw")), 0);
    for (const char* k : {"x", "y", "z"}) EXPECT_TRUE(std::isfinite(std::stod(r.at(k))));
  }
}

TEST(InjectBitflip, FlipBeforeLoadIsRefused) {
  Fixture f(RandomModelHead::kLstm, 4);
  for (int seed = 1; seed <= 5; ++seed) {
    const auto j = f.Run("--inject bitflip-weights --seed " + std::to_string(seed), nullptr, 3);
    EXPECT_EQ(j["outcome"], "model_rejected");
    EXPECT_EQ(j["status"], "corrupt weights");
    EXPECT_EQ(j["faults_injected"], 1);
    EXPECT_EQ(j["weight_corruptions_detected"], 1);
    EXPECT_EQ(j["frames"], 0);
    EXPECT_EQ(j["heap_allocations"], 0);
  }
}

// Checking before every frame: every flip is caught before a pose is computed on it, the model
// is reloaded, and every pose equals the clean run's (an FC head keeps no state).
TEST(InjectBitflip, RecheckEveryFrameNeverComputesOnCorruptWeights) {
  Fixture f(RandomModelHead::kFullyConnected);
  Rows clean, faulty;
  f.Run("", &clean);
  const auto j = f.Run("--inject bitflip-weights --inject-rate 0.2 --recheck-every 1 --seed 3", &faulty);
  EXPECT_GT(j["faults_injected"].get<int>(), 3);
  EXPECT_EQ(j["weight_corruptions_detected"], j["faults_injected"]);
  EXPECT_EQ(j["reloads"], j["faults_injected"]);
  EXPECT_EQ(j["weight_checks"], f.frames);
  EXPECT_EQ(j["poses_from_corrupt_weights"], 0);
  EXPECT_EQ(j["detection_delay_frames_max"], 0);
  EXPECT_EQ(j["invalid_outputs"], 0);
  EXPECT_EQ(j["heap_allocations"], 0);
  ASSERT_EQ(faulty.size(), clean.size());
  for (size_t i = 0; i < clean.size(); ++i) {
    EXPECT_EQ(RawPose(faulty[i]), RawPose(clean[i])) << i;
    if (faulty[i].at("fault") == "bitflip-weights") {
      EXPECT_EQ(faulty[i].at("reset"), "reload") << i;
    }
  }
}

// Checking every 4th frame: poses between a flip and its check may be wrong (counted), none
// after the check.
TEST(InjectBitflip, PeriodicRecheckStopsCorruptPosesAtDetection) {
  Fixture f(RandomModelHead::kFullyConnected);
  Rows clean, faulty;
  f.Run("", &clean);
  const auto j = f.Run("--inject bitflip-weights --inject-rate 0.15 --recheck-every 4 --seed 5", &faulty);
  EXPECT_GT(j["faults_injected"].get<int>(), 2);
  EXPECT_GT(j["weight_corruptions_detected"].get<int>(), 0);
  EXPECT_EQ(j["reloads"], j["weight_corruptions_detected"]);
  EXPECT_EQ(j["weight_checks"], f.frames / 4);
  EXPECT_LE(j["detection_delay_frames_max"].get<int>(), 3);
  int corrupt_rows = 0;
  ASSERT_EQ(faulty.size(), clean.size());
  for (size_t i = 0; i < clean.size(); ++i) {
    if (faulty[i].at("weights_corrupt") == "1") {
      ++corrupt_rows;
      EXPECT_NE(i % 4, 0u) << "a checked frame ran on corrupt weights";
    } else {
      EXPECT_EQ(RawPose(faulty[i]), RawPose(clean[i])) << i;
    }
  }
  EXPECT_EQ(j["poses_from_corrupt_weights"], corrupt_rows);
  EXPECT_GT(corrupt_rows, 0);
}

TEST(InjectTruncate, BadFramesAreErrorsAndTheStreamContinues) {
  Fixture f(RandomModelHead::kLstm);
  Rows rows;
  const auto j = f.Run("--inject truncate-frame --inject-rate 0.3 --seed 2", &rows);
  EXPECT_EQ(j["outcome"], "completed");
  EXPECT_GT(j["faults_injected"].get<int>(), 5);
  EXPECT_EQ(j["frame_errors"], j["faults_injected"]);
  EXPECT_EQ(j["frames"], f.frames);
  EXPECT_EQ(j["poses"].get<int>() + j["frame_errors"].get<int>(), f.frames);
  EXPECT_EQ(j["invalid_outputs"], 0);
  EXPECT_EQ(j["heap_allocations"], 0);
  ASSERT_EQ(rows.size(), size_t(f.frames));
  for (const auto& r : rows) {
    const bool damaged = r.at("fault") == "truncated-frame" || r.at("fault") == "short-stride";
    EXPECT_EQ(r.at("status"), damaged ? "frame_error" : "ok") << r.at("frame");
  }
  ExpectValidPoses(rows);
}

// Dropped frames show up as timestamp gaps; with --gap-reset K the head restarts after K or
// more missing frames, and stays as it is after smaller gaps.
TEST(InjectDrop, GapsAreCountedAndResetTheHead) {
  Fixture f(RandomModelHead::kLstm);
  for (const int k : {1, 2}) {
    Rows rows;
    const auto j = f.Run("--inject drop-frame --inject-rate 0.3 --seed 4 --gap-reset " + std::to_string(k), &rows);
    EXPECT_GT(j["faults_injected"].get<int>(), 5);
    EXPECT_EQ(j["frames"].get<int>(), f.frames - j["faults_injected"].get<int>());
    int missing = 0, resets = 0, previous = -1;
    for (const auto& r : rows) {
      const int record = std::stoi(r.at("record"));
      const int gap = previous < 0 ? 0 : record - previous - 1;
      missing += gap;
      const bool reset = gap >= k;
      resets += reset;
      EXPECT_EQ(r.at("reset"), reset ? "gap" : "") << record;
      previous = record;
    }
    EXPECT_EQ(j["frames_missing"], missing);
    EXPECT_EQ(j["resets_gap"], resets);
    EXPECT_GT(resets, 0);
    EXPECT_EQ(j["invalid_outputs"], 0);
    EXPECT_EQ(j["heap_allocations"], 0);
    ExpectValidPoses(rows);
  }
}

// Random state and window features: outputs stay valid poses, and the sliding window is itself
// again once the last corrupted feature has left it (window_length frames later).
TEST(InjectStaleState, SlidingWindowRecoversWithinTheWindow) {
  Fixture f(RandomModelHead::kLstm);
  Rows clean, faulty;
  f.Run("", &clean);
  const auto j = f.Run("--inject stale-state --inject-rate 0.1 --seed 6", &faulty);
  const int window = j["window_length"];
  EXPECT_GT(j["faults_injected"].get<int>(), 1);
  EXPECT_EQ(j["invalid_outputs"], 0);
  ExpectValidPoses(faulty);
  int differing = 0, last_fault = -1000;
  ASSERT_EQ(faulty.size(), clean.size());
  for (size_t i = 0; i < clean.size(); ++i) {
    if (faulty[i].at("fault") == "stale-state") last_fault = static_cast<int>(i);
    const bool same = RawPose(faulty[i]) == RawPose(clean[i]);
    differing += same ? 0 : 1;
    // Corrupted before frame i: frames i .. i + window - 2 still hold a corrupted feature.
    if (static_cast<int>(i) - last_fault >= window - 1) {
      EXPECT_TRUE(same) << i;
    }
  }
  EXPECT_GT(differing, 0);  // the corruption did reach the outputs
}

// Carried state: random state persists until a reset, and the outputs are the clean run's
// again from the reset on.
TEST(InjectStaleState, CarriedStateRecoversAtReset) {
  Fixture f(RandomModelHead::kLstm);
  Rows clean, faulty;
  f.Run("--mode carried --reset-every 8", &clean);
  const auto j = f.Run("--mode carried --reset-every 8 --inject stale-state --inject-rate 0.1 --seed 7", &faulty);
  EXPECT_GT(j["faults_injected"].get<int>(), 1);
  EXPECT_EQ(j["invalid_outputs"], 0);
  ExpectValidPoses(faulty);
  bool corrupted = false;
  int differing = 0;
  for (size_t i = 0; i < clean.size(); ++i) {
    if (faulty[i].at("reset") == "periodic") corrupted = false;  // the reset comes after the fault
    if (faulty[i].at("fault") == "stale-state" && faulty[i].at("reset").empty()) corrupted = true;
    const bool same = RawPose(faulty[i]) == RawPose(clean[i]);
    differing += same ? 0 : 1;
    if (!corrupted) {
      EXPECT_TRUE(same) << i;
    }
  }
  EXPECT_GT(differing, 0);
}

// Every seed and every mode: never an invalid output.
TEST(InjectAll, NoInvalidOutputInAnyMode) {
  Fixture f(RandomModelHead::kLstm, 24);
  for (const char* mode : {"truncate-frame", "drop-frame", "stale-state"}) {
    for (const char* head : {"window", "carried"}) {
      for (int seed = 1; seed <= 3; ++seed) {
        Rows rows;
        const auto j = f.Run(
            std::string("--inject ") + mode + " --inject-rate 0.5 --mode " + head + " --seed " + std::to_string(seed),
            &rows);
        EXPECT_EQ(j["invalid_outputs"], 0) << mode << " " << head << " " << seed;
        EXPECT_EQ(j["heap_allocations"], 0);
        ExpectValidPoses(rows);
      }
    }
  }
}

// The CRC catches every single-bit flip of a weight value at load. Flips between the weight
// buffers land in alignment padding (harmless) or in FlatBuffer framing such as a buffer's
// length (the verifier or, as the covered bytes move, the CRC rejects them); on this model and
// seed none of them loads with a different pose.
TEST(BitflipTrials, CrcCatchesEveryFlipOfAWeightValue) {
  Fixture f(RandomModelHead::kLstm, 1);
  const auto run = RunFwSim(f.dir, "--model " + f.model + " --bitflip-trials 400 --seed 8 --json");
  ASSERT_EQ(run.exit_code, 0) << run.err;
  const auto j = run.json();
  EXPECT_EQ(j["trials"], 400);
  EXPECT_GT(j["value_flips"].get<int>(), 300);
  EXPECT_EQ(j["value_detected_by_crc"], j["value_flips"]);
  EXPECT_EQ(j["crc_detection_rate"], 1.0);
  EXPECT_EQ(j["value_flips"].get<int>() + j["outside_flips"].get<int>(), 400);
  EXPECT_EQ(j["outside_loaded_different_output"], 0);
  EXPECT_EQ(j["silent_corruptions"], 0);
  EXPECT_EQ(j["heap_allocations"], 0);
}

TEST(BitflipTrials, WholeFileOutcomesAddUp) {
  Fixture f(RandomModelHead::kFullyConnected, 1);
  const auto run =
      RunFwSim(f.dir, "--model " + f.model + " --bitflip-trials 300 --bitflip-region file --seed 9 --json");
  ASSERT_EQ(run.exit_code, 0) << run.err;
  const auto j = run.json();
  EXPECT_EQ(j["region_begin"], 0);
  for (const char* where : {"value", "outside"}) {
    const std::string w = where;
    EXPECT_EQ(j[w + "_flips"].get<int>(),
              j[w + "_detected_by_crc"].get<int>() + j[w + "_rejected_by_verifier"].get<int>() +
                  j[w + "_loaded_same_output"].get<int>() + j[w + "_loaded_different_output"].get<int>());
  }
  EXPECT_EQ(j["value_detected_by_crc"], j["value_flips"]);
  EXPECT_GT(j["outside_flips"].get<int>(), 0);
  EXPECT_EQ(j["heap_allocations"], 0);
}

// Every single bit of a format-3 file, one at a time: none loads (before the file CRC, flips in
// the tables outside the buffers loaded and changed the pose). The model is the smallest with
// every operator kind (18 KB, 144 thousand loads, 5 s).
TEST(BitflipTrials, EveryBitOfTheFileIsDetected) {
  const ScratchDir dir;
  model_file::RandomModelOptions options;
  options.arch = model_file::RandomModelArch::kTiny;
  options.head = RandomModelHead::kLstm;
  options.input_size = 16;
  options.width = 0.25;
  options.fc_units = 8;
  options.lstm_units = 4;
  options.packed_weights = false;
  options.progress = false;
  const std::string model = dir.File("small.kestrel");
  testing::WriteBytes(model, model_file::GenerateRandomModel(options));
  const auto run = RunFwSim(dir, "--model " + model + " --bitflip-trials all --bitflip-region file --json");
  ASSERT_EQ(run.exit_code, 0) << run.err;
  const auto j = run.json();
  EXPECT_EQ(j["integrity"], "whole file");
  EXPECT_EQ(j["region_begin"], 0);
  EXPECT_EQ(j["trials"].get<int64_t>(), 8 * j["region_end"].get<int64_t>());
  EXPECT_EQ(j["loaded_undetected"], 0);
  EXPECT_EQ(j["value_detected_by_crc"], j["value_flips"]);
  EXPECT_EQ(j["outside_loaded_same_output"], 0);
  EXPECT_EQ(j["outside_loaded_different_output"], 0);
  EXPECT_EQ(j["detection_rate"], 1.0);
}

}  // namespace
}  // namespace kestrel::fwsim
