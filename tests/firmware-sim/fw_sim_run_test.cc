// kestrel-fw-sim end to end on generated models and streams: the JSON report, zero heap
// allocations, the deadline accounting as documented, stream and setup errors.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <string>

#include "fw_sim_test_support.h"
#include "kestrel/kernels/select.h"
#include "kestrel/memory_planner.h"
#include "kestrel/model.h"
#include "kestrel/session.h"

namespace kestrel::fwsim {
namespace {

using model_file::RandomModelHead;
using testing::ReadCsv;
using testing::RunFwSim;
using testing::ScratchDir;
using testing::StreamSpec;

struct Fixture {
  ScratchDir dir;
  std::string model;
  std::string stream;
  std::vector<uint8_t> model_bytes;
  explicit Fixture(RandomModelHead head = RandomModelHead::kLstm, int frames = 16) {
    model = dir.File("model.kestrel");
    model_bytes = testing::WriteTinyModel(model, head);
    stream = dir.File("stream.kstream");
    StreamSpec spec;
    spec.frames = frames;
    testing::WriteBytes(stream, testing::StreamBytes(spec));
  }
  std::string Args(const std::string& extra = "") const {
    return "--model " + model + " --stream " + stream + " " + extra;
  }
};

TEST(FwSimRun, ReportsEveryKeyAndAllocatesNothing) {
  Fixture f;
  const std::string csv = f.dir.File("frames.csv");
  const auto run = RunFwSim(f.dir, f.Args("--json --csv " + csv));
  ASSERT_EQ(run.exit_code, 0) << run.err;
  const nlohmann::json j = run.json();
  for (const char* key : {"frames",
                          "poses",
                          "latency_ms_p50",
                          "latency_ms_p99",
                          "deadline_misses",
                          "overruns",
                          "late_starts",
                          "start_delay_ms_max",
                          "arena_bytes",
                          "arena_lower_bound_bytes",
                          "arena_capacity_bytes",
                          "heap_allocations",
                          "stack_bytes",
                          "stack_bytes_push",
                          "position_error_m_median",
                          "orientation_error_deg_median",
                          "invalid_outputs",
                          "frame_errors",
                          "frames_missing",
                          "faults_injected",
                          "mode",
                          "window_length",
                          "rate_hz"}) {
    EXPECT_TRUE(j.contains(key)) << key;
  }
  EXPECT_EQ(j["outcome"], "completed");
  EXPECT_EQ(j["frames"], 16);
  EXPECT_EQ(j["poses"], 16);
  EXPECT_EQ(j["heap_allocations"], 0);
  EXPECT_EQ(j["invalid_outputs"], 0);
  EXPECT_EQ(j["mode"], "window");
  EXPECT_EQ(j["window_length"], 4);  // the model's sequence_length
  EXPECT_EQ(j["rate_hz"], 10.0);
  EXPECT_EQ(j["ground_truth_frames"], 16);
  EXPECT_GT(j["latency_ms_p50"].get<double>(), 0);
  EXPECT_GE(j["latency_ms_p99"].get<double>(), j["latency_ms_p50"].get<double>());
  EXPECT_GT(j["position_error_m_median"].get<double>(), 0);
#if !defined(__SANITIZE_ADDRESS__)
  EXPECT_GT(j["stack_bytes_push"].get<int64_t>(), 256);
  EXPECT_GE(j["stack_bytes"].get<int64_t>(), j["stack_bytes_push"].get<int64_t>());
  EXPECT_LT(j["stack_bytes"].get<int64_t>(), 256 * 1024);
#endif

  // The arena is exactly what the runtime's planner asks for on this model.
  model_file::AlignedBytes bytes(f.model_bytes);
  Model model;
  ASSERT_TRUE(model.Load(bytes.data(), bytes.size()).ok());
  model_file::AlignedBytes scratch(MemoryPlan::BookkeepingBytes(model));
  MemoryReport need;
  ASSERT_TRUE(Session::Measure(model, SessionOptions(), scratch.data(), scratch.size(), &need).ok());
  EXPECT_EQ(j["arena_bytes"].get<size_t>(), need.arena_bytes);
  EXPECT_EQ(j["arena_lower_bound_bytes"].get<size_t>(), need.lower_bound_bytes);

  // Every row has a unit quaternion and the errors the simulator computed from the truth.
  const auto rows = ReadCsv(csv);
  ASSERT_EQ(rows.size(), 16u);
  std::vector<double> position_errors;
  for (size_t i = 0; i < rows.size(); ++i) {
    const auto& r = rows[i];
    EXPECT_EQ(r.at("status"), "ok");
    double norm = 0;
    for (const char* k : {"qw", "qx", "qy", "qz"}) norm += std::pow(std::stod(r.at(k)), 2);
    EXPECT_NEAR(std::sqrt(norm), 1, 1e-5);
    double truth_position[3], truth_orientation[4];
    testing::TruthPose(static_cast<int>(i), truth_position, truth_orientation);
    const double e = std::hypot(std::stod(r.at("x")) - truth_position[0], std::stod(r.at("y")) - truth_position[1],
                                std::stod(r.at("z")) - truth_position[2]);
    EXPECT_NEAR(std::stod(r.at("position_error_m")), e, 1e-4);
    position_errors.push_back(e);
  }
  std::sort(position_errors.begin(), position_errors.end());
  EXPECT_NEAR(j["position_error_m_median"].get<double>(), 0.5 * (position_errors[7] + position_errors[8]), 1e-4);
}

// The kernels' scratch lives in the arena (the planner places it), so a frame's push needs at
// most 16 KiB of stack on every kernel table this build and CPU have (issue 20's bound for an
// RTOS task), and the arena the simulator reports is the one planned for that table.
TEST(FwSimRun, PushStackStaysWithin16KiBOnEveryTable) {
#if defined(__SANITIZE_ADDRESS__)
  GTEST_SKIP() << "AddressSanitizer moves frames to a fake stack: nothing to measure";
#else
  Fixture f;
  int tables = 0;
  for (const char* name : {"reference", "avx2", "avx512_vnni", "neon", "neon_dot"}) {
    kernels::KernelChoice choice;
    ASSERT_TRUE(kernels::ParseKernelChoice(name, &choice));
    if (!kernels::KernelChoiceAvailable(choice)) continue;
    ++tables;
    SCOPED_TRACE(name);
    const auto run = RunFwSim(f.dir, f.Args(std::string("--json --kernels ") + name));
    ASSERT_EQ(run.exit_code, 0) << run.err;
    const nlohmann::json j = run.json();
    EXPECT_EQ(j["kernels"], name);
    EXPECT_LE(j["stack_bytes_push"].get<int64_t>(), 16 * 1024);
    model_file::AlignedBytes bytes(f.model_bytes);
    Model model;
    ASSERT_TRUE(model.Load(bytes.data(), bytes.size()).ok());
    model_file::AlignedBytes scratch(MemoryPlan::BookkeepingBytes(model));
    SessionOptions options;
    options.kernels = choice;
    MemoryReport need;
    ASSERT_TRUE(Session::Measure(model, options, scratch.data(), scratch.size(), &need).ok());
    EXPECT_EQ(j["arena_bytes"].get<size_t>(), need.arena_bytes);
  }
  EXPECT_GE(tables, 2);  // the reference and at least one optimised table on x86-64 and AArch64
#endif
}

TEST(FwSimRun, TextModePrintsEveryPoseAndASummary) {
  Fixture f(RandomModelHead::kFullyConnected, 5);
  const auto run = RunFwSim(f.dir, f.Args());
  ASSERT_EQ(run.exit_code, 0) << run.err;
  int pose_lines = 0;
  std::stringstream lines(run.out);
  for (std::string line; std::getline(lines, line);) pose_lines += line.rfind("frame ", 0) == 0 ? 1 : 0;
  EXPECT_EQ(pose_lines, 5);
  EXPECT_NE(run.out.find("heap allocations 0"), std::string::npos) << run.out;
}

TEST(FwSimRun, CarriedModeAndPeriodicResets) {
  Fixture f;
  const auto run = RunFwSim(f.dir, f.Args("--json --mode carried --reset-every 5"));
  ASSERT_EQ(run.exit_code, 0) << run.err;
  const auto j = run.json();
  EXPECT_EQ(j["mode"], "carried");
  EXPECT_EQ(j["window_length"], 0);
  EXPECT_EQ(j["resets_periodic"], 3);  // before frames 5, 10 and 15
  EXPECT_EQ(j["heap_allocations"], 0);
}

// A camera far faster than the network: every frame overruns, every one after the first starts
// behind its predecessor, and every one misses.
TEST(FwSimDeadlines, HighRateMissesEveryFrame) {
  Fixture f;
  const auto run = RunFwSim(f.dir, f.Args("--json --rate 1000000"));
  ASSERT_EQ(run.exit_code, 0) << run.err;
  const auto j = run.json();
  EXPECT_EQ(j["deadline_misses"], 16);
  EXPECT_EQ(j["overruns"], 16);
  EXPECT_EQ(j["late_starts"], 15);
  EXPECT_GT(j["start_delay_ms_max"].get<double>(), 0);
}

TEST(FwSimDeadlines, LowRateMissesNothing) {
  Fixture f;
  const auto run = RunFwSim(f.dir, f.Args("--json --rate 0.01"));
  ASSERT_EQ(run.exit_code, 0) << run.err;
  const auto j = run.json();
  EXPECT_EQ(j["deadline_misses"], 0);
  EXPECT_EQ(j["overruns"], 0);
  EXPECT_EQ(j["late_starts"], 0);
  EXPECT_EQ(j["start_delay_ms_max"], 0);
}

// Checks the CSV's per-frame timing against the definition and the JSON's counts against the
// rows; fast mode derives start and finish, real-time mode measures them.
void CheckAccounting(const nlohmann::json& j, const std::vector<std::map<std::string, std::string>>& rows,
                     bool realtime) {
  const double period = 1e6 / j["rate_hz"].get<double>();
  int misses = 0, overruns = 0, late = 0;
  double previous_finish = 0;
  for (size_t i = 0; i < rows.size(); ++i) {
    const auto& r = rows[i];
    const double arrival = std::stod(r.at("arrival_us")), start = std::stod(r.at("start_us"));
    const double finish = std::stod(r.at("finish_us")), compute = std::stod(r.at("compute_us"));
    EXPECT_NEAR(arrival, i * period, 1e-3 * std::max(1.0, period * 1e-6));
    if (realtime) {
      EXPECT_GE(start, arrival - 1e-3) << i;  // it slept until the frame was there
      EXPECT_GE(start, previous_finish - 1e-3) << i;
    } else {
      EXPECT_NEAR(start, std::max(arrival, i > 0 ? previous_finish : arrival), 2e-3) << i;
    }
    EXPECT_NEAR(finish, start + compute, 2e-3) << i;
    const bool miss = finish - arrival > period, overrun = compute > period;
    const bool late_start = i > 0 && previous_finish > arrival;
    EXPECT_EQ(r.at("deadline_miss"), miss ? "1" : "0") << i;
    EXPECT_EQ(r.at("overrun"), overrun ? "1" : "0") << i;
    EXPECT_EQ(r.at("late_start"), late_start ? "1" : "0") << i;
    misses += miss;
    overruns += overrun;
    late += late_start;
    previous_finish = finish;
  }
  EXPECT_EQ(j["deadline_misses"], misses);
  EXPECT_EQ(j["overruns"], overruns);
  EXPECT_EQ(j["late_starts"], late);
}

TEST(FwSimDeadlines, RateNearTheLatencyMixesHitsAndMisses) {
  Fixture f(RandomModelHead::kLstm, 40);
  auto run = RunFwSim(f.dir, f.Args("--json"));
  ASSERT_EQ(run.exit_code, 0) << run.err;
  // A period equal to the median compute time: about half the frames overrun.
  const double rate = 1e3 / run.json()["latency_ms_p50"].get<double>();
  const std::string csv = f.dir.File("frames.csv");
  run = RunFwSim(f.dir, f.Args("--json --rate " + std::to_string(rate) + " --csv " + csv));
  ASSERT_EQ(run.exit_code, 0) << run.err;
  const auto rows = ReadCsv(csv);
  ASSERT_EQ(rows.size(), 40u);
  CheckAccounting(run.json(), rows, false);
  EXPECT_GT(run.json()["deadline_misses"].get<int>(), 0);
}

TEST(FwSimDeadlines, RealTimeSleepsToTheFrameTimes) {
  Fixture f(RandomModelHead::kFullyConnected, 8);
  const std::string csv = f.dir.File("frames.csv");
  // 8 frames at 50 Hz: 140 ms from the first arrival to the last.
  const auto before = std::chrono::steady_clock::now();
  const auto run = RunFwSim(f.dir, f.Args("--json --realtime --rate 50 --csv " + csv));
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - before).count();
  ASSERT_EQ(run.exit_code, 0) << run.err;
  EXPECT_GE(seconds, 0.14);
  EXPECT_EQ(run.json()["realtime"], true);
  const auto rows = ReadCsv(csv);
  ASSERT_EQ(rows.size(), 8u);
  CheckAccounting(run.json(), rows, true);
  EXPECT_EQ(run.json()["heap_allocations"], 0);
}

TEST(FwSimErrors, StreamErrorsStopWithTheOffsetAndField) {
  Fixture f;
  std::vector<uint8_t> bytes = testing::StreamBytes(StreamSpec());
  bytes[0] = 'X';
  testing::WriteBytes(f.stream, bytes);
  auto run = RunFwSim(f.dir, f.Args("--json"));
  EXPECT_EQ(run.exit_code, 2);
  EXPECT_NE(run.err.find("offset 0, field magic"), std::string::npos) << run.err;
  EXPECT_EQ(run.json()["outcome"], "setup_failed");

  // A record broken in the middle of the stream: the frames before it run, then it stops.
  bytes = testing::StreamBytes(StreamSpec());
  const size_t record = 72 + 128 * 30;
  testing::SetU32(&bytes, 96 + 5 * record + 12, 7);
  testing::WriteBytes(f.stream, bytes);
  run = RunFwSim(f.dir, f.Args("--json"));
  EXPECT_EQ(run.exit_code, 2);
  EXPECT_NE(run.err.find("record 5, field pixel_bytes): 7"), std::string::npos) << run.err;
  EXPECT_EQ(run.json()["outcome"], "stream_error");
  EXPECT_EQ(run.json()["frames"], 5);

  bytes = testing::StreamBytes(StreamSpec());
  bytes.resize(50);
  testing::WriteBytes(f.stream, bytes);
  run = RunFwSim(f.dir, f.Args());
  EXPECT_EQ(run.exit_code, 2);
  EXPECT_NE(run.err.find("truncated header"), std::string::npos) << run.err;
}

TEST(FwSimErrors, ArenaTooSmallFailsCleanly) {
  Fixture f;
  const auto run = RunFwSim(f.dir, f.Args("--json --arena-limit 4096"));
  EXPECT_EQ(run.exit_code, 2);
  const auto j = run.json();
  EXPECT_EQ(j["status"], "arena too small");
  EXPECT_NE(j["message"].get<std::string>().find("holds 4096"), std::string::npos) << j["message"];
  EXPECT_EQ(j["frames"], 0);
  EXPECT_EQ(j["heap_allocations"], 0);
}

TEST(FwSimErrors, BadModelAndCommandLine) {
  Fixture f;
  testing::WriteBytes(f.model, std::vector<uint8_t>(100, 7));
  auto run = RunFwSim(f.dir, f.Args("--json"));
  EXPECT_EQ(run.exit_code, 3);
  EXPECT_EQ(run.json()["status"], "invalid model");
  run = RunFwSim(f.dir, f.Args("--rate -3"));
  EXPECT_EQ(run.exit_code, 1);
  EXPECT_NE(run.err.find("--rate"), std::string::npos);
  run = RunFwSim(f.dir, f.Args("--inject bitflip"));
  EXPECT_EQ(run.exit_code, 1);
  run = RunFwSim(f.dir, "--stream " + f.stream);
  EXPECT_EQ(run.exit_code, 1);
  EXPECT_NE(run.err.find("--model is required"), std::string::npos);
}

}  // namespace
}  // namespace kestrel::fwsim
