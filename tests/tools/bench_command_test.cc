// `kestrel bench` and `kestrel onnx` through the command line (KESTREL_BIN_DIR), and the timing
// summary they report. Speed itself is never asserted.
#include <gtest/gtest.h>
#include <onnx/onnx_pb.h>

#include <cstdlib>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>

#include "kestrel/kernels/select.h"
#include "kestrel/model.h"
#include "kestrel/model_stats.h"
#include "kestrel/schema/kestrel_model_generated.h"
#include "tests/support/command.h"
#include "tools/host/kernel_choice.h"
#include "tools/host/timing.h"
#include "trainer/model_file/model_file.h"
#include "trainer/model_file/random_model.h"

namespace kestrel {
namespace {

using test_support::CommandResult;
using test_support::ScratchDir;

// `kestrel ARGS` (test_support::RunKestrel) with its scratch directory for the captured output.
CommandResult RunKestrel(const std::string& arguments) {
  const ScratchDir dir;
  return test_support::RunKestrel(dir, arguments);
}

std::string TinyModelFile(const std::string& name, model_file::RandomModelHead head) {
  model_file::RandomModelOptions options;
  options.arch = model_file::RandomModelArch::kTiny;
  options.head = head;
  options.input_size = 40;
  options.progress = false;
  const std::string path = test_support::ProcessTempPath(name);
  model_file::WriteFileAtomically(path, model_file::GenerateRandomModel(options));
  return path;
}

TEST(TimingSummary, MedianP99MeanMinMax) {
  const host::TimingSummary odd = host::Summarize({5, 1, 3, 2, 4});
  EXPECT_EQ(odd.count, 5);
  EXPECT_DOUBLE_EQ(odd.median_ms, 3);
  EXPECT_DOUBLE_EQ(odd.p99_ms, 5);
  EXPECT_DOUBLE_EQ(odd.mean_ms, 3);
  EXPECT_DOUBLE_EQ(odd.min_ms, 1);
  EXPECT_DOUBLE_EQ(odd.max_ms, 5);
  EXPECT_DOUBLE_EQ(host::Summarize({4, 1, 3, 2}).median_ms, 2.5);
  std::vector<double> hundred;
  for (int i = 100; i >= 1; --i) hundred.push_back(i);
  EXPECT_DOUBLE_EQ(host::Summarize(hundred).p99_ms, 99);  // nearest rank: 99 of 100 at or below
  std::vector<double> fifty(50, 1.0);
  fifty[7] = 9.0;
  EXPECT_DOUBLE_EQ(host::Summarize(fifty).p99_ms, 9.0);  // rank ceil(49.5) = 50: the largest
  EXPECT_THROW(host::Summarize({}), std::invalid_argument);
}

TEST(BenchCommand, JsonHasTheKeysAndConsistentOperatorTimes) {
  const std::string model_path = TinyModelFile("bench_lstm.kestrel", model_file::RandomModelHead::kLstm);
  const CommandResult result = RunKestrel("bench --model " + model_path + " --frames 4 --warmup 1 --json");
  ASSERT_EQ(result.exit_code, 0) << result.err;
  const nlohmann::json j = nlohmann::json::parse(result.out);
  for (const char* key : {"model",
                          "kernels",
                          "threads",
                          "frames",
                          "warmup",
                          "input",
                          "timed",
                          "head_mode",
                          "window_length",
                          "macs",
                          "median_ms",
                          "p99_ms",
                          "mean_ms",
                          "min_ms",
                          "max_ms",
                          "gmacs_per_s",
                          "preprocess_ms",
                          "arena_bytes",
                          "load_average_before",
                          "load_average_after",
                          "ops"}) {
    EXPECT_TRUE(j.contains(key)) << key;
  }
  const kernels::KernelTable* fastest = nullptr;
  ASSERT_TRUE(kernels::SelectKernels(kernels::KernelChoice::kAuto, &fastest).ok());
  EXPECT_EQ(j["kernels"], fastest->name);  // auto
  EXPECT_EQ(j["threads"], 1);
  EXPECT_EQ(j["frames"], 4);
  EXPECT_EQ(j["head_mode"], "window");
  EXPECT_LE(j["median_ms"].get<double>(), j["p99_ms"].get<double>());
  EXPECT_LE(j["min_ms"].get<double>(), j["median_ms"].get<double>());

  const model_file::AlignedBytes bytes = model_file::ReadFileAligned(model_path);
  Model model;
  ASSERT_TRUE(model.Load(bytes.data(), bytes.size()).ok());
  const ModelStats stats = ComputeModelStats(model);
  const int window = j["window_length"];
  EXPECT_EQ(window, model.fb().sequence_length());
  EXPECT_EQ(j["macs"].get<int64_t>(), stats.macs + (window - 1) * stats.recurrent_macs);
  int operators = 0;
  for (int s = 0; s < kStageCount; ++s) operators += model.operator_count(static_cast<Stage>(s));
  ASSERT_EQ(j["ops"].size(), size_t(operators));

  double op_ms = 0;
  int64_t op_macs = 0;
  for (const auto& op : j["ops"]) {
    for (const char* key : {"stage", "index", "name", "type", "shape", "macs", "ms", "share", "gmacs_per_s"}) {
      EXPECT_TRUE(op.contains(key)) << key;
    }
    EXPECT_GE(op["ms"].get<double>(), 0.0);
    op_ms += op["ms"].get<double>();
    op_macs += op["macs"].get<int64_t>();
  }
  EXPECT_EQ(op_macs, j["macs"].get<int64_t>());
  // Operators and preprocessing happen inside the timed push.
  EXPECT_LE(op_ms + j["preprocess_ms"].get<double>(), j["mean_ms"].get<double>() * 1.0001);
}

TEST(BenchCommand, CarriedStateRunsTheCellsOncePerFrame) {
  const std::string model_path = TinyModelFile("bench_carried.kestrel", model_file::RandomModelHead::kLstm);
  const CommandResult result =
      RunKestrel("bench --model " + model_path + " --frames 2 --warmup 0 --mode carried --json");
  ASSERT_EQ(result.exit_code, 0);
  const nlohmann::json j = nlohmann::json::parse(result.out);
  const model_file::AlignedBytes bytes = model_file::ReadFileAligned(model_path);
  Model model;
  ASSERT_TRUE(model.Load(bytes.data(), bytes.size()).ok());
  EXPECT_EQ(j["macs"].get<int64_t>(), ComputeModelStats(model).macs);
}

TEST(BenchCommand, RunsEveryTableOnTwoThreads) {
  const std::string model_path = TinyModelFile("bench_threads.kestrel", model_file::RandomModelHead::kFullyConnected);
  for (const kernels::KernelTable* table : host::AvailableKernelTables()) {
    const CommandResult result = RunKestrel("bench --model " + model_path +
                                            " --frames 2 --warmup 0 --threads 2 --kernels " + table->name + " --json");
    ASSERT_EQ(result.exit_code, 0) << table->name;
    const nlohmann::json j = nlohmann::json::parse(result.out);
    EXPECT_EQ(j["kernels"], table->name);
    EXPECT_EQ(j["threads"], 2);
  }
}

TEST(BenchCommand, UnknownKernelsFail) {
  const std::string model_path = TinyModelFile("bench_fc.kestrel", model_file::RandomModelHead::kFullyConnected);
  EXPECT_NE(RunKestrel("bench --model " + model_path + " --frames 1 --kernels no-such-isa").exit_code, 0);
}

TEST(OnnxCommand, WritesFloatAndQdqFiles) {
  const std::string model_path = TinyModelFile("onnx_cmd.kestrel", model_file::RandomModelHead::kFullyConnected);
  for (const std::string flavour : {"float", "qdq"}) {
    const std::string out = test_support::ProcessTempPath("onnx_cmd_" + flavour + ".onnx");
    const CommandResult result =
        RunKestrel("onnx --model " + model_path + " --out " + out + (flavour == "qdq" ? " --qdq" : ""));
    ASSERT_EQ(result.exit_code, 0);
    onnx::ModelProto onnx_model;
    std::ifstream in(out, std::ios::binary);
    ASSERT_TRUE(onnx_model.ParseFromIstream(&in));
    std::string recorded;
    for (const auto& entry : onnx_model.metadata_props()) {
      if (entry.key() == "kestrel_onnx_flavour") recorded = entry.value();
    }
    EXPECT_EQ(recorded, flavour);
    EXPECT_EQ(onnx_model.opset_import(0).version(), 13);
  }
  EXPECT_NE(RunKestrel("onnx --model /nonexistent.kestrel --out " + test_support::ProcessTempPath("x.onnx")).exit_code,
            0);
}

}  // namespace
}  // namespace kestrel
