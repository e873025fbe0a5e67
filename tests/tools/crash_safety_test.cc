// Crash safety of `kestrel train` and `kestrel export`, as a user runs them (docs/reliability.md):
//  - a training run SIGKILLed at random moments (at least 5 times) and each time continued with
//    --resume: every resume starts from the last checkpoint, every file in the run directory
//    parses whenever the process dies (checkpoint, log.csv, config.json, plots), and the run
//    ends equal, bit for bit, to one that was never interrupted;
//  - `kestrel export` SIGKILLed at random moments never leaves a partial model file;
//  - a model file truncated or changed after export fails `kestrel inspect` with a clear message.
// The kill moments are drawn from the seed in KESTREL_KILL_SEED (default: a fresh one, printed).
#include <gtest/gtest.h>

#include <cinttypes>
#include <cmath>
#include <cstdio>
#include <map>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <random>
#include <regex>
#include <set>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <torch/torch.h>

#include "kestrel/model.h"
#include "tests/tools/reliability_test_support.h"
#include "trainer/data/dataset.h"
#include "trainer/export/exporter.h"
#include "trainer/model_file/model_file.h"
#include "trainer/train/checkpoint.h"
#include "trainer/util/atomic_file.h"

namespace kestrel {
namespace {

namespace fs = std::filesystem;
using test_support::CommandResult;
using testing::Concat;
using testing::Kestrel;
using testing::KestrelProcess;
using testing::ReadFile;

// ---- what a killed run leaves behind ----

struct RunFiles {
  bool has_checkpoint = false;
  int64_t global_step = -1;
};

// Every file of the run directory parses; returns what the checkpoint says.
RunFiles CheckRunDirectory(const fs::path& run, const std::string& reference_config, const std::string& log_header,
                           const std::string& when) {
  SCOPED_TRACE(when);
  RunFiles files;
  if (!fs::exists(run)) return files;  // killed before it created the run directory
  for (const fs::directory_entry& entry : fs::directory_iterator(run)) {
    const std::string name = entry.path().filename().string();
    if (util::IsAtomicTemporary(name)) continue;  // what the killed process was writing
    if (name == "config.json") {
      EXPECT_EQ(ReadFile(entry.path()), reference_config) << "config.json differs or is half-written";
      EXPECT_NO_THROW(nlohmann::json::parse(ReadFile(entry.path())));
    } else if (name == "checkpoint.pt") {
      files.has_checkpoint = true;
      try {
        const train::TrainConfig config = train::ReadCheckpointConfig(entry.path());
        model::PoseNet net(train::ModelOptions(config));
        train::PoseLoss loss(train::LossOptions(config));
        std::vector<torch::Tensor> parameters = net->parameters();
        for (const torch::Tensor& p : loss->parameters()) parameters.push_back(p);
        torch::optim::Adam optimizer(parameters);
        files.global_step = train::LoadCheckpoint(entry.path(), net, &loss, &optimizer, torch::kCPU).global_step;
      } catch (const std::exception& error) {
        ADD_FAILURE() << "checkpoint.pt does not load: " << error.what();
      }
    } else if (name == "log.csv") {
      const std::string text = ReadFile(entry.path());
      if (text.empty()) {
        ADD_FAILURE() << "empty log.csv";
        continue;
      }
      EXPECT_EQ(text.back(), '\n') << "log.csv ends inside a line";
      std::istringstream lines(text);
      std::string line;
      std::getline(lines, line);
      EXPECT_EQ(line, log_header);
      const auto cells = [](const std::string& l) { return std::count(l.begin(), l.end(), ',') + 1; };
      for (int number = 2; std::getline(lines, line); ++number) {
        EXPECT_EQ(cells(line), cells(log_header)) << "log.csv:" << number << ": " << line;
        std::istringstream row(line);
        for (std::string cell; std::getline(row, cell, ',');) {
          if (cell.empty()) continue;
          size_t used = 0;
          EXPECT_NO_THROW(std::stod(cell, &used)) << "log.csv:" << number << ": " << cell;
          EXPECT_EQ(used, cell.size()) << "log.csv:" << number << ": " << cell;
        }
      }
    } else if (entry.path().extension() == ".png") {
      EXPECT_FALSE(cv::imread(entry.path().string()).empty()) << name << " does not decode";
    } else {
      ADD_FAILURE() << "unexpected file " << name;
    }
  }
  return files;
}

// The "resume: ... (global step N)" line of a resumed process; -1 if it restarted from step 0.
int64_t ResumedFromStep(const std::string& err) {
  std::smatch match;
  static const std::regex resumed(R"(resume: .* \(global step (\d+)\))");
  if (std::regex_search(err, match, resumed)) return std::stoll(match[1]);
  return -1;
}

void ExpectSameParameters(const fs::path& a, const fs::path& b) {
  const train::TrainConfig config = train::ReadCheckpointConfig(a);
  model::PoseNet net_a(train::ModelOptions(config)), net_b(train::ModelOptions(config));
  const int64_t step_a = train::LoadCheckpoint(a, net_a, nullptr, nullptr, torch::kCPU).global_step;
  const int64_t step_b = train::LoadCheckpoint(b, net_b, nullptr, nullptr, torch::kCPU).global_step;
  EXPECT_EQ(step_a, step_b);
  const auto pa = net_a->named_parameters(), pb = net_b->named_parameters();
  ASSERT_EQ(pa.size(), pb.size());
  for (const auto& p : pa) EXPECT_TRUE(torch::equal(p.value(), pb[p.key()])) << p.key();
  const auto ba = net_a->named_buffers(), bb = net_b->named_buffers();
  for (const auto& p : ba) EXPECT_TRUE(torch::equal(p.value(), bb[p.key()])) << p.key();
}

// log.csv without the timing columns, which differ from run to run.
std::vector<std::string> LogWithoutTimings(const fs::path& run) {
  std::istringstream lines(ReadFile(run / "log.csv"));
  std::string line;
  std::getline(lines, line);
  std::vector<std::string> header;
  std::istringstream header_cells(line);
  for (std::string cell; std::getline(header_cells, cell, ',');) header.push_back(cell);
  const std::set<std::string> timings = {"seconds", "images_per_second", "data_wait_share"};
  std::vector<std::string> rows;
  while (std::getline(lines, line)) {
    std::istringstream cells(line + ",");
    std::string row, cell;
    for (size_t i = 0; std::getline(cells, cell, ',') && i < header.size(); ++i) {
      if (timings.count(header[i]) == 0) row += header[i] + "=" + cell + " ";
    }
    rows.push_back(row);
  }
  return rows;
}

uint32_t KillSeed() {
  const char* seed = std::getenv("KESTREL_KILL_SEED");
  return seed != nullptr ? uint32_t(std::strtoul(seed, nullptr, 10)) : std::random_device()();
}

TEST(CrashSafetyTest, TrainingKilledAtRandomMomentsResumesFromItsLastCheckpoint) {
  test_support::ScratchDir dir;
  const fs::path data = testing::WriteKitchenDataset(dir.path() / "data");
  const std::vector<std::string> flags = testing::TinyTrainFlags(data);

  // The uninterrupted run: what every killed run must end as, and how long a run takes.
  const fs::path reference = dir.path() / "reference";
  const testing::TimedResult uninterrupted =
      testing::RunKestrelTimed(dir, Concat({"train", "--out", reference.string()}, flags));
  ASSERT_EQ(uninterrupted.result.exit_code, 0) << uninterrupted.result.err;
  const std::string reference_config = ReadFile(reference / "config.json");
  std::string log_header;
  std::getline(std::istringstream(ReadFile(reference / "log.csv")), log_header);

  const uint32_t seed = KillSeed();
  std::printf("kill seed %u (KESTREL_KILL_SEED=%u repeats these moments); uninterrupted run %.2f s\n", seed, seed,
              uninterrupted.seconds);
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> moment(0.0, uninterrupted.seconds);

  constexpr int kKills = 5;
  int kills = 0, finished_runs = 0, resumes_checked = 0, advanced = 0;
  for (int run_index = 0; kills < kKills; ++run_index) {
    const fs::path run = dir.path() / ("run" + std::to_string(run_index));
    int64_t last_step = 0;  // of the checkpoint the next process must start from
    bool has_checkpoint = false;
    for (int trial = 0;; ++trial) {
      std::vector<std::string> args;
      if (fs::exists(run / "config.json")) {
        args = {"train", "--resume", run.string()};
      } else {
        args = Concat({"train", "--out", run.string()}, flags);  // killed before it wrote anything
      }
      const std::string name = "run" + std::to_string(run_index) + "_" + std::to_string(trial);
      KestrelProcess process(args, dir.path(), name);
      const bool kill_now = kills < kKills;
      const double delay = moment(rng);
      if (kill_now) std::this_thread::sleep_for(std::chrono::duration<double>(delay));
      const bool killed = kill_now ? process.Kill() : (process.Wait(), false);
      if (!killed) {
        EXPECT_EQ(process.exit_code(), 0) << process.err();
      }
      if (args[1] == "--resume") {
        const int64_t from = ResumedFromStep(process.err());
        // A process killed before its first line proves nothing; any later line must be right.
        if (from >= 0 || process.err().find("has no checkpoint yet") != std::string::npos) {
          ++resumes_checked;
          EXPECT_EQ(from, has_checkpoint ? last_step : -1) << "resumed from the wrong step:\n" << process.err();
        }
      }
      const RunFiles files = CheckRunDirectory(run, reference_config, log_header, name);
      EXPECT_GE(files.global_step, has_checkpoint ? last_step : -1) << "the checkpoint went back";
      std::printf("%s: %s after %.2f s; checkpoint %s\n", name.c_str(), killed ? "SIGKILL" : "finished",
                  process.seconds(),
                  files.has_checkpoint ? ("at step " + std::to_string(files.global_step)).c_str() : "none yet");
      if (files.has_checkpoint && files.global_step > last_step) ++advanced;
      has_checkpoint = files.has_checkpoint;
      if (has_checkpoint) last_step = files.global_step;
      if (!killed) break;
      ++kills;
    }
    ++finished_runs;
    ExpectSameParameters(reference / "checkpoint.pt", run / "checkpoint.pt");
    EXPECT_EQ(LogWithoutTimings(run), LogWithoutTimings(reference));
    for (const fs::directory_entry& entry : fs::directory_iterator(run)) {
      EXPECT_FALSE(util::IsAtomicTemporary(entry.path())) << "left behind: " << entry.path();
    }
  }
  std::printf(
      "%d kills, %d resumes that printed their start step, checkpoint advanced in %d processes, %d runs "
      "finished equal to the uninterrupted run\n",
      kills, resumes_checked, advanced, finished_runs);
  EXPECT_GE(kills, kKills);
}

// ---- export ----

bool LoadsWithCrc(const fs::path& model) {
  const model_file::AlignedBytes bytes = model_file::ReadFileAligned(model.string());
  Model loaded;
  const Status status = loaded.Load(bytes.data(), bytes.size());
  if (!status.ok()) ADD_FAILURE() << model << ": " << status.message();
  return status.ok();
}

TEST(CrashSafetyTest, ExportKilledAtRandomMomentsNeverLeavesAPartialModel) {
  test_support::ScratchDir dir;
  const fs::path run = testing::TrainShortRun(testing::WriteKitchenDataset(dir.path() / "data"), dir);
  const fs::path out = dir.path() / "models";
  fs::create_directories(out);
  const fs::path model = out / "model.kestrel";
  const std::vector<std::string> args = {"export",
                                         "--checkpoint",
                                         run.string(),
                                         "--calib-data",
                                         (dir.path() / "data").string(),
                                         "--out",
                                         model.string(),
                                         "--calib-frames",
                                         "24",
                                         "--golden",
                                         "2",
                                         "--threads",
                                         "1"};
  const testing::TimedResult first = testing::RunKestrelTimed(dir, args);
  ASSERT_EQ(first.result.exit_code, 0) << first.result.err;
  const std::string exported = ReadFile(model);
  fs::remove(model);
  fs::remove(exporter::GoldenPathFor(model));

  const uint32_t seed = KillSeed();
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> moment(0.0, first.seconds);
  int kills = 0;
  for (int trial = 0; kills < 6; ++trial) {
    KestrelProcess process(args, dir.path(), "export" + std::to_string(trial));
    std::this_thread::sleep_for(std::chrono::duration<double>(moment(rng)));
    const bool killed = process.Kill();
    kills += killed ? 1 : 0;
    if (!killed) {
      EXPECT_EQ(process.exit_code(), 0) << process.err();
    }
    const bool has_model = fs::exists(model);
    std::printf("export %d: %s after %.2f s; model file %s\n", trial, killed ? "SIGKILL" : "finished",
                process.seconds(), has_model ? "complete" : "absent");
    for (const fs::directory_entry& entry : fs::directory_iterator(out)) {
      const fs::path name = entry.path().filename();
      EXPECT_TRUE(name == model.filename() || name == exporter::GoldenPathFor(model).filename() ||
                  util::IsAtomicTemporary(name))
          << "unexpected file " << name;
    }
    if (has_model) {
      EXPECT_TRUE(LoadsWithCrc(model));
      EXPECT_EQ(ReadFile(model), exported) << "export " << trial << " left a different model";
    }
    if (!killed) {
      fs::remove(model);
      fs::remove(exporter::GoldenPathFor(model));
    }
  }
  std::printf("kill seed %u: %d exports killed\n", seed, kills);
}

// ---- damaged model files ----

TEST(CrashSafetyTest, ModelChangedAfterExportFailsInspect) {
  test_support::ScratchDir dir;
  const fs::path run = testing::TrainShortRun(testing::WriteKitchenDataset(dir.path() / "data"), dir);
  const fs::path model = dir.path() / "model.kestrel";
  const CommandResult exported =
      Kestrel(dir, {"export", "--checkpoint", run.string(), "--calib-data", (dir.path() / "data").string(), "--out",
                    model.string(), "--calib-frames", "8", "--golden", "0", "--threads", "1"});
  ASSERT_EQ(exported.exit_code, 0) << exported.err;
  const std::string bytes = ReadFile(model);
  ASSERT_EQ(Kestrel(dir, {"inspect", model.string()}).exit_code, 0);

  const auto inspect_damaged = [&](const std::string& damaged, const std::string& name) {
    const fs::path file = dir.path() / (name + ".kestrel");
    testing::WriteFile(file, damaged);
    return Kestrel(dir, {"inspect", file.string()});
  };
  // Truncated: at the end, mid-file, to the header only, to nothing.
  for (size_t size : {bytes.size() - 1, bytes.size() / 2, size_t{8}, size_t{0}}) {
    const CommandResult r = inspect_damaged(bytes.substr(0, size), "truncated" + std::to_string(size));
    EXPECT_EQ(r.exit_code, 1) << size << " bytes";
    EXPECT_NE(r.err.find("invalid model"), std::string::npos) << r.err;
  }
  // One weight byte flipped: the structure verifies, the CRC names the damage (exit 2).
  {
    const model_file::AlignedBytes aligned = model_file::ReadFileAligned(model.string());
    Model loaded;
    ASSERT_TRUE(loaded.Load(aligned.data(), aligned.size()).ok());
    int32_t weights = -1;
    for (int32_t t = 0; t < loaded.tensor_count() && weights < 0; ++t) {
      if (loaded.constant_data(t) != nullptr) weights = t;
    }
    ASSERT_GE(weights, 0);
    const size_t at = size_t(loaded.constant_data(weights) - aligned.data());
    std::string damaged = bytes;
    damaged[at] = static_cast<char>(damaged[at] ^ 0x10);
    const CommandResult r = inspect_damaged(damaged, "weight_flipped");
    EXPECT_EQ(r.exit_code, 2) << r.err;
    EXPECT_NE(r.err.find("corrupt weights: CRC-32"), std::string::npos) << r.err;
    EXPECT_NE(r.out.find("MISMATCH"), std::string::npos) << r.out;
  }
  // Header bytes: the root offset and the file identifier.
  {
    std::string damaged = bytes;
    damaged[0] = static_cast<char>(damaged[0] ^ 0x40);
    const CommandResult root = inspect_damaged(damaged, "root_flipped");
    EXPECT_EQ(root.exit_code, 1);
    EXPECT_NE(root.err.find("invalid model"), std::string::npos) << root.err;
    damaged = bytes;
    damaged[5] = static_cast<char>(damaged[5] ^ 0x01);
    const CommandResult identifier = inspect_damaged(damaged, "identifier_flipped");
    EXPECT_EQ(identifier.exit_code, 1);
    EXPECT_NE(identifier.err.find("identifier"), std::string::npos) << identifier.err;
  }
}

}  // namespace
}  // namespace kestrel
