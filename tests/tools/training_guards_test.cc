// Training and export that cannot be derailed (docs/reliability.md): an epoch that ends on one
// sample, a resumed run that had already ended, commands pointed at their own inputs, thread
// counts, non-finite numbers and configuration errors, each through the command line as a user
// meets them. One test per class of input.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "tests/tools/reliability_test_support.h"

namespace kestrel {
namespace {

namespace fs = std::filesystem;
using test_support::CommandResult;
using testing::Concat;
using testing::Kestrel;
using testing::ReadFile;

nlohmann::json JsonOf(const CommandResult& r, const std::string& what) {
  EXPECT_EQ(r.exit_code, 0) << what << ":\n" << r.err;
  try {
    return nlohmann::json::parse(r.out);
  } catch (const std::exception& error) {
    ADD_FAILURE() << what << ": no JSON on stdout: " << error.what() << "\n" << r.out;
    return nlohmann::json::object();
  }
}

// A network whose last inception block sees a 1x1 feature map (32x32 input), where a batch of
// one frame gives BatchNorm one value per channel.
std::vector<std::string> SmallNetworkFlags(const fs::path& data) {
  return {"--data", data.string(), "--width", "0.25", "--input-size", "32", "--fc-features", "32", "--dropout", "0",
          "--lr",   "1e-3",        "--seed",  "3",    "--threads",    "1",  "--workers",     "1"};
}

// `flags` with `name` set to `value` (replaced where it is there: a flag given twice is an error).
std::vector<std::string> With(std::vector<std::string> flags, const std::string& name, const std::string& value) {
  for (size_t i = 0; i + 1 < flags.size(); ++i) {
    if (flags[i] == name) {
      flags[i + 1] = value;
      return flags;
    }
  }
  return Concat(flags, {name, value});
}

fs::path TenFrames(const fs::path& dir) {
  testing::WritePoseList(dir / "poses_train.txt", 0, 10);
  testing::WritePoseList(dir / "poses_test.txt", 200, 4);
  return dir;
}

TEST(TrainingGuardTest, AnEpochEndingOnOneSampleTrainsAndResumesToTheSameRun) {
  test_support::ScratchDir dir;
  const fs::path data = TenFrames(dir.path() / "data");
  // 10 frames in batches of 3: 3, 3 and 4 (the lone tenth sample joins the third batch).
  const std::vector<std::string> flags =
      Concat(SmallNetworkFlags(data), {"--batch", "3", "--epochs", "2", "--eval-every", "0", "--json"});
  const nlohmann::json whole =
      JsonOf(Kestrel(dir, Concat({"train", "--out", (dir.path() / "whole").string()}, flags)), "train");
  EXPECT_EQ(whole.value("global_step", -1), 6);
  EXPECT_EQ(whole.value("outcome", ""), "finished");

  // Stopped inside the first epoch and resumed: the same batches, the same network.
  const fs::path run = dir.path() / "resumed";
  const CommandResult stopped =
      Kestrel(dir, Concat({"train", "--out", run.string()}, Concat(flags, {"--max-steps", "2"})));
  ASSERT_EQ(stopped.exit_code, 0) << stopped.err;
  const nlohmann::json resumed =
      JsonOf(Kestrel(dir, {"train", "--resume", run.string(), "--max-steps", "0", "--json"}), "resume");
  EXPECT_EQ(resumed.value("global_step", -1), 6);
  ASSERT_TRUE(whole.contains("train") && resumed.contains("train"));
  EXPECT_EQ(resumed["train"], whole["train"]) << "the resumed run's last epoch differs from the uninterrupted one";
}

TEST(TrainingGuardTest, ResumingARunThatHadEndedChangesNothing) {
  test_support::ScratchDir dir;
  const fs::path data = TenFrames(dir.path() / "data");
  struct Case {
    const char* name;
    std::vector<std::string> stop;
    const char* message;
  };
  for (const Case& c : {Case{"max_steps", {"--epochs", "3", "--max-steps", "2"}, "already stopped after 2 steps"},
                        Case{"epochs", {"--epochs", "1"}, "already finished 1 epochs (2 steps)"}}) {
    SCOPED_TRACE(c.name);
    const fs::path run = dir.path() / c.name;
    const CommandResult first =
        Kestrel(dir, Concat({"train", "--out", run.string()},
                            Concat(SmallNetworkFlags(data), Concat({"--batch", "5", "--eval-every", "0"}, c.stop))));
    ASSERT_EQ(first.exit_code, 0) << first.err;
    const std::string checkpoint = ReadFile(run / "checkpoint.pt");
    const std::string log = ReadFile(run / "log.csv");
    for (int resume = 0; resume < 2; ++resume) {
      const CommandResult again = Kestrel(dir, {"train", "--resume", run.string(), "--json"});
      const nlohmann::json result = JsonOf(again, "resume");
      EXPECT_EQ(result.value("global_step", -1), 2);
      EXPECT_NE(result.value("message", "").find(std::string("nothing to do: ") + run.string() + " " + c.message),
                std::string::npos)
          << result.dump();
      EXPECT_TRUE(ReadFile(run / "checkpoint.pt") == checkpoint) << "resume " << resume << " changed the checkpoint";
      EXPECT_EQ(ReadFile(run / "log.csv"), log);
    }
  }
}

TEST(OwnInputTest, NoCommandWritesOverWhatItReads) {
  test_support::ScratchDir dir;
  const fs::path data = testing::WriteKitchenDataset(dir.path() / "data");
  const fs::path run = testing::TrainShortRun(data, dir);
  const fs::path model = dir.path() / "model.kestrel";
  ASSERT_EQ(Kestrel(dir, {"testmodel", "--arch", "tiny", "--out", model.string()}).exit_code, 0);
  const std::vector<std::string> export_args = {
      "export", "--checkpoint", run.string(), "--calib-data", data.string(), "--golden", "0", "--threads", "1"};
  const fs::path labels = data / "poses_train.txt";
  const fs::path checkpoint = run / "checkpoint.pt";
  struct Case {
    std::vector<std::string> args;
    fs::path input;  // what the command must leave as it was
  };
  const std::vector<Case> cases = {
      {Concat(export_args, {"--out", checkpoint.string()}), checkpoint},
      {Concat(export_args, {"--out", (run / "." / "config.json").string()}), run / "config.json"},
      {Concat(export_args, {"--out", labels.string()}), labels},
      {Concat(export_args, {"--out", (dir.path() / "m.kestrel").string(), "--onnx", checkpoint.string()}), checkpoint},
      {{"golden", "--model", model.string(), "--out", model.string()}, model},
      {{"onnx", "--model", model.string(), "--out", model.string()}, model},
      {{"stream", "--data", data.string(), "--out", labels.string()}, labels},
      {{"stream", "--data", data.string() + "/", "--out", labels.string()}, labels},
      {Concat({"train", "--out", data.string()}, testing::TinyTrainFlags(data)), labels},
  };
  for (const Case& c : cases) {
    const std::string line = testing::ShellWords(c.args);
    const std::string before = ReadFile(c.input);
    const CommandResult r = Kestrel(dir, c.args);
    EXPECT_EQ(r.exit_code, 1) << line << "\n" << r.err;
    EXPECT_TRUE(r.err.find("never writes over what it reads") != std::string::npos ||
                r.err.find("which this command reads") != std::string::npos)
        << line << "\n"
        << r.err;
    EXPECT_TRUE(ReadFile(c.input) == before) << line << " changed " << c.input;
  }
  // Two outputs of one command in one file.
  const CommandResult twice = Kestrel(
      dir, Concat(export_args, {"--out", (dir.path() / "same").string(), "--onnx", (dir.path() / "same").string()}));
  EXPECT_EQ(twice.exit_code, 1);
  EXPECT_NE(twice.err.find("--onnx " + (dir.path() / "same").string() + " is also --out"), std::string::npos)
      << twice.err;
}

// Export writes the model, its golden file and copies (ONNX, C array): an output it cannot write
// stops it before the first, so no model is left without the copies asked for.
TEST(OwnInputTest, AnUnwritableOutputStopsExportBeforeItWritesAny) {
  test_support::ScratchDir dir;
  const fs::path data = testing::WriteKitchenDataset(dir.path() / "data");
  const fs::path run = testing::TrainShortRun(data, dir);
  const fs::path model = dir.path() / "model.kestrel";
  const fs::path not_a_folder = dir.path() / "plain-file";
  testing::WriteFile(not_a_folder, "a file, not a folder");
  fs::create_directories(dir.path() / "a-folder");
  const std::vector<std::string> export_args = {"export",      "--checkpoint", run.string(),  "--calib-data",
                                                data.string(), "--golden",     "2",           "--threads",
                                                "1",           "--out",        model.string()};
  struct Case {
    std::string flag;
    fs::path path;
    std::string message;
  };
  for (const Case& c : {Case{"--onnx", not_a_folder / "model.onnx", "does not exist or is not a folder"},
                        Case{"--onnx-qdq", dir.path() / "a-folder", "is a folder: give a file name"},
                        Case{"--c-array", dir.path() / "absent" / "model.c", "does not exist or is not a folder"}}) {
    const CommandResult r = Kestrel(dir, Concat(export_args, {c.flag, c.path.string()}));
    EXPECT_EQ(r.exit_code, 1) << c.flag << "\n" << r.err;
    EXPECT_NE(r.err.find(c.flag + " " + c.path.string()), std::string::npos) << r.err;
    EXPECT_NE(r.err.find(c.message), std::string::npos) << r.err;
    EXPECT_FALSE(fs::exists(model)) << c.flag << ": the model was written although " << c.flag << " cannot be";
    EXPECT_FALSE(fs::exists(dir.path() / "model.golden")) << c.flag;
  }
  const CommandResult good = Kestrel(dir, Concat(export_args, {"--onnx", (dir.path() / "model.onnx").string(),
                                                               "--c-array", (dir.path() / "model.c").string()}));
  EXPECT_EQ(good.exit_code, 0) << good.err;
  for (const char* name : {"model.kestrel", "model.golden", "model.onnx", "model.c"}) {
    EXPECT_TRUE(fs::exists(dir.path() / name)) << name;
  }
}

TEST(FlagBoundsTest, ThreadAndWorkerCountsAreBounded) {
  test_support::ScratchDir dir;
  const fs::path data = TenFrames(dir.path() / "data");
  const fs::path run = dir.path() / "run";
  const CommandResult threads =
      Kestrel(dir, Concat({"train", "--out", run.string()}, With(SmallNetworkFlags(data), "--threads", "1000")));
  EXPECT_EQ(threads.exit_code, 1);
  EXPECT_NE(threads.err.find("threads 1000: this process may use"), std::string::npos) << threads.err;
  const CommandResult workers =
      Kestrel(dir, Concat({"train", "--out", run.string()}, With(SmallNetworkFlags(data), "--workers", "1000")));
  EXPECT_EQ(workers.exit_code, 1);
  EXPECT_NE(workers.err.find("workers must lie in [0, 64] (loader threads), not 1000"), std::string::npos)
      << workers.err;
  EXPECT_FALSE(fs::exists(run));
}

TEST(FlagBoundsTest, NonFiniteNumbersAreRefusedNamingTheFlagOrKey) {
  test_support::ScratchDir dir;
  const fs::path data = TenFrames(dir.path() / "data");
  const fs::path run = dir.path() / "run";
  const std::vector<std::string> train = SmallNetworkFlags(data);
  auto train_with = [&](const std::string& flag, const std::string& value) {
    return Concat({"train", "--out", run.string()}, With(train, flag, value));
  };
  testing::WriteFile(dir.path() / "flight.mp4", "not read: the flags are refused first");
  testing::WriteFile(dir.path() / "log.csv", "not read either");
  struct Case {
    std::vector<std::string> args;
    std::string named;
  };
  const std::vector<Case> cases = {
      {train_with("--width", "inf"), "--width"},
      {train_with("--lr", "inf"), "--lr"},
      {train_with("--sx-init", "nan"), "--sx-init"},
      {train_with("--view-translation", "1e999"), "--view-translation"},
      {train_with("--intrinsics", "500,500,inf,240"), "--intrinsics"},
      {{"export", "--checkpoint", run.string(), "--calib-data", data.string(), "--out",
        (dir.path() / "m.kestrel").string(), "--percentile", "nan"},
       "--percentile"},
      {{"import", "video", "--video", (dir.path() / "flight.mp4").string(), "--poses",
        (dir.path() / "log.csv").string(), "--out", (dir.path() / "flight").string(), "--time-offset", "nan"},
       "--time-offset"},
  };
  for (const Case& c : cases) {
    const CommandResult r = Kestrel(dir, c.args);
    EXPECT_NE(r.exit_code, 0) << testing::ShellWords(c.args);
    EXPECT_NE(r.err.find(c.named + ": must be a finite number"), std::string::npos)
        << testing::ShellWords(c.args) << "\n"
        << r.err;
  }
  // A config file: JSON has no infinity, and a number beyond double (1e999) is refused naming the file.
  const fs::path config = dir.path() / "config.json";
  testing::WriteFile(config, "{\"learning_rate\": 1e999}");
  const CommandResult from_file = Kestrel(dir, train_with("--config", config.string()));
  EXPECT_EQ(from_file.exit_code, 1);
  EXPECT_NE(from_file.err.find("kestrel: error: " + config.string() + ": "), std::string::npos) << from_file.err;
  EXPECT_NE(from_file.err.find("1e999"), std::string::npos) << from_file.err;
  EXPECT_FALSE(fs::exists(run));
}

// Resume promises the uninterrupted run bit for bit, so it must be the same frames and the same
// run: --data with other frames, and a checkpoint another run wrote beside this run's
// config.json, are refused unless --resume-anyway; a moved copy of the same frames is fine.
TEST(TrainingGuardTest, ResumeRefusesOtherFramesAndAnotherRunsCheckpoint) {
  test_support::ScratchDir dir;
  const fs::path data = TenFrames(dir.path() / "data");
  const fs::path other = dir.path() / "other";
  testing::WritePoseList(other / "poses_train.txt", 20, 10);
  testing::WritePoseList(other / "poses_test.txt", 200, 4);
  const fs::path moved = dir.path() / "moved";
  fs::copy(data, moved);
  const std::vector<std::string> flags =
      Concat(SmallNetworkFlags(data), {"--batch", "5", "--epochs", "2", "--eval-every", "0", "--max-steps", "1"});
  const fs::path run = dir.path() / "run";
  ASSERT_EQ(Kestrel(dir, Concat({"train", "--out", run.string()}, flags)).exit_code, 0);
  const std::string checkpoint = ReadFile(run / "checkpoint.pt");

  const CommandResult refused =
      Kestrel(dir, {"train", "--resume", run.string(), "--data", other.string(), "--max-steps", "2"});
  EXPECT_EQ(refused.exit_code, 1);
  EXPECT_NE(refused.err.find("--resume: " + other.string() + " gives other training or validation frames"),
            std::string::npos)
      << refused.err;
  EXPECT_NE(refused.err.find("give --resume-anyway"), std::string::npos) << refused.err;
  EXPECT_TRUE(ReadFile(run / "checkpoint.pt") == checkpoint) << "a refused resume changed the checkpoint";

  // Another run's checkpoint (another seed) beside this run's config.json.
  const fs::path stranger = dir.path() / "stranger";
  ASSERT_EQ(Kestrel(dir, Concat({"train", "--out", stranger.string()}, With(flags, "--seed", "4"))).exit_code, 0);
  const fs::path mixed = dir.path() / "mixed";
  fs::create_directories(mixed);
  fs::copy_file(run / "config.json", mixed / "config.json");
  fs::copy_file(stranger / "checkpoint.pt", mixed / "checkpoint.pt");
  const CommandResult foreign = Kestrel(dir, {"train", "--resume", mixed.string(), "--max-steps", "2"});
  EXPECT_EQ(foreign.exit_code, 1);
  EXPECT_NE(foreign.err.find("has seed = 4 where " + (mixed / "config.json").string() + " has 3: it is another run's"),
            std::string::npos)
      << foreign.err;

  // The same frames elsewhere resume; other frames go on only when asked to, and say so.
  EXPECT_EQ(Kestrel(dir, {"train", "--resume", run.string(), "--data", moved.string(), "--max-steps", "2"}).exit_code,
            0);
  const CommandResult anyway = Kestrel(
      dir, {"train", "--resume", run.string(), "--data", other.string(), "--max-steps", "3", "--resume-anyway"});
  EXPECT_EQ(anyway.exit_code, 0) << anyway.err;
  EXPECT_NE(anyway.err.find("going on with them (--resume-anyway)"), std::string::npos) << anyway.err;
}

TEST(TrainingGuardTest, AConfigurationErrorLeavesNoRunBehind) {
  test_support::ScratchDir dir;
  const fs::path data = TenFrames(dir.path() / "data");
  struct Case {
    std::vector<std::string> flags;
    std::string message;
  };
  const std::vector<Case> cases = {
      {{"--head", "lstm", "--sequence-length", "20"}, "no window of 20 consecutive frames"},
      {{"--augment-pan", "10", "--augment-rotation", "5"}, "intrinsics"},
      {{"--batch", "2", "--max-steps", "1"}, ""},  // the good one: the folder appears
  };
  for (size_t i = 0; i < cases.size(); ++i) {
    const fs::path run = dir.path() / ("run" + std::to_string(i));
    const CommandResult r =
        Kestrel(dir, Concat({"train", "--out", run.string()}, Concat(SmallNetworkFlags(data), cases[i].flags)));
    if (cases[i].message.empty()) {
      EXPECT_EQ(r.exit_code, 0) << r.err;
      EXPECT_TRUE(fs::exists(run / "config.json"));
      continue;
    }
    EXPECT_EQ(r.exit_code, 1) << r.err;
    EXPECT_NE(r.err.find(cases[i].message), std::string::npos) << r.err;
    EXPECT_FALSE(fs::exists(run)) << "a refused run left " << run;
  }
}

}  // namespace
}  // namespace kestrel
