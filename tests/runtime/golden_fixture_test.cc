// The committed golden fixture (tests/fixtures/golden/, README.md there): a tiny LSTM model and
// golden vectors the integer reference made for it on deterministic inputs, in both head modes.
//  - On x86-64, where it was made, regenerating model and golden files gives the committed
//    bytes, so the fixture cannot go stale silently when the generator, the integer reference
//    or the formats change (make_fixture.sh regenerates it).
//  - On every build (x86-64, and AArch64 under qemu in the aarch64 preset), every kernel table
//    the CPU runs replays the committed files with no difference on one and on two threads:
//    the runtime gives x86's bits on every ISA.
#include <gtest/gtest.h>

#include <cstdint>
#include <cstdlib>
#include <memory>
#include <string>
#include <vector>

#include "kestrel/kernels/select.h"
#include "kestrel/model.h"
#include "kestrel/schema/kestrel_model_generated.h"
#include "tools/host/thread_pool.h"
#include "trainer/integer_reference/golden.h"
#include "trainer/model_file/model_builder.h"
#include "trainer/model_file/model_file.h"
#include "trainer/model_file/random_model.h"

namespace kestrel {
namespace {

using kernels::KernelChoice;

// What tests/fixtures/golden/make_fixture.sh passes to `kestrel testmodel` and `kestrel golden`.
constexpr const char* kModelFile = "tiny_lstm_32.kestrel";
constexpr int kFrames = 5;
constexpr uint32_t kInputSeed = 1;
struct GoldenFile {
  const char* name;
  HeadMode mode;
};
constexpr GoldenFile kGoldenFiles[] = {{"tiny_lstm_32_window.golden", HeadMode::kSlidingWindow},
                                       {"tiny_lstm_32_carried.golden", HeadMode::kCarriedState}};

model_file::RandomModelOptions FixtureModelOptions() {
  model_file::RandomModelOptions options;  // testmodel's defaults, but for these
  options.arch = model_file::RandomModelArch::kTiny;
  options.head = model_file::RandomModelHead::kLstm;
  options.input_size = 32;
  options.sequence_length = 3;
  options.lstm_units = 16;
  options.progress = false;
  return options;
}

std::string FixturePath(const std::string& name) {
  const char* source = std::getenv("KESTREL_SOURCE_DIR");
  return std::string(source != nullptr ? source : KESTREL_DEFAULT_SOURCE_DIR) + "/tests/fixtures/golden/" + name;
}

std::vector<uint8_t> ReadFixture(const std::string& name) {
  const model_file::AlignedBytes file = model_file::ReadFileAligned(FixturePath(name));
  return std::vector<uint8_t>(file.data(), file.data() + file.size());
}

TEST(GoldenFixture, RegeneratesToTheCommittedBytes) {
#if !defined(__x86_64__)
  GTEST_SKIP() << "the fixture is made on x86-64 (floating-point calibration of the test model); other ISAs "
                  "replay it";
#endif
  const std::vector<uint8_t> model = ReadFixture(kModelFile);
  EXPECT_TRUE(model_file::GenerateRandomModel(FixtureModelOptions()) == model)
      << kModelFile << " is stale: run tests/fixtures/golden/make_fixture.sh";
  for (const GoldenFile& g : kGoldenFiles) {
    const std::vector<uint8_t> made = integer_reference::SerializeGolden(
        integer_reference::MakeDeterministicGolden(model, g.mode, 0, kFrames, kInputSeed), model);
    EXPECT_TRUE(made == ReadFixture(g.name)) << g.name << " is stale: run tests/fixtures/golden/make_fixture.sh";
  }
}

TEST(GoldenFixture, EveryTableReplaysTheCommittedVectorsExactly) {
  const std::vector<uint8_t> model = ReadFixture(kModelFile);
  host::ThreadPool two_threads(2);
  for (const KernelChoice choice : {KernelChoice::kReference, KernelChoice::kAvx2, KernelChoice::kAvx512Vnni,
                                    KernelChoice::kNeon, KernelChoice::kNeonDot}) {
    if (!kernels::KernelChoiceAvailable(choice)) continue;
    for (const GoldenFile& g : kGoldenFiles) {
      const integer_reference::GoldenSet golden = integer_reference::ParseGolden(ReadFixture(g.name), model);
      ASSERT_EQ(golden.frames.size(), size_t(kFrames));
      for (WorkerPool* workers : {static_cast<WorkerPool*>(nullptr), static_cast<WorkerPool*>(&two_threads)}) {
        const integer_reference::GoldenReplay r = integer_reference::ReplayGolden(model, golden, choice, workers);
        const std::string label = std::string(g.name) + " on " + kernels::KernelChoiceName(choice) +
                                  (workers == nullptr ? ", 1 thread" : ", 2 threads");
        EXPECT_EQ(r.frames, kFrames) << label;
        EXPECT_GT(r.compared_values, 0) << label;
        EXPECT_EQ(r.mismatched_values, 0) << label << ": " << r.first_mismatch;
      }
    }
  }
#if defined(__aarch64__)
  EXPECT_TRUE(kernels::KernelChoiceAvailable(KernelChoice::kNeon));  // every AArch64 CPU: an optimised table ran
#endif
}

// The fixture's model as it was committed before format 3 (same weights and tables, no file CRC):
// it still loads, flagged as checked in its weights only, and replays today's vectors exactly.
TEST(GoldenFixture, AFormat1FileLoadsWithItsWeightsCheckedOnlyAndReplays) {
  const std::vector<uint8_t> old = ReadFixture("tiny_lstm_32_format1.kestrel");
  const model_file::AlignedBytes aligned(old);
  Model model;
  const Status loaded = model.Load(aligned.data(), aligned.size());
  ASSERT_TRUE(loaded.ok()) << loaded.message();
  EXPECT_EQ(model.fb().format_version(), 1u);
  EXPECT_EQ(model.integrity_coverage(), IntegrityCoverage::kWeightsOnly);
  const integer_reference::GoldenSet golden = integer_reference::ParseGolden(ReadFixture(kGoldenFiles[0].name), old);
  const integer_reference::GoldenReplay r = integer_reference::ReplayGolden(old, golden);
  EXPECT_EQ(r.frames, kFrames);
  EXPECT_EQ(r.mismatched_values, 0) << r.first_mismatch;
}

// The first golden frame is a camera frame: replaying it runs the model file's own InputSpec, so
// a model whose pixel transform changed after the vectors were made (here without the mean and
// std the verifier would derive it from, and sealed again, as a writer's bug would leave it)
// differs from its input tensor on.
TEST(GoldenFixture, TheReplayPreprocessesTheCameraFrameThroughTheModelsInputSpec) {
  const std::vector<uint8_t> model = ReadFixture(kModelFile);
  const integer_reference::GoldenSet golden = integer_reference::ParseGolden(ReadFixture(kGoldenFiles[0].name), model);
  ASSERT_FALSE(golden.frames.at(0).camera.empty());
  EXPECT_EQ(golden.frames.at(0).camera.width, 3 * 32 + 1);
  EXPECT_EQ(integer_reference::ReplayGolden(model, golden).mismatched_values, 0);

  std::unique_ptr<fb::ModelT> changed(fb::GetModel(model.data())->UnPack());
  changed->input->mean.clear();
  changed->input->std.clear();
  changed->input->pixel_multiplier_q16.at(0) += 64;
  const std::vector<uint8_t> bytes = model_file::Serialize(*changed);
  const integer_reference::GoldenReplay r = integer_reference::ReplayGolden(bytes, golden);
  EXPECT_GT(r.mismatched_values, 0);
  EXPECT_NE(r.first_mismatch.find("frame 0, input tensor (the model's InputSpec on the camera frame)"),
            std::string::npos)
      << r.first_mismatch;
}

}  // namespace
}  // namespace kestrel
