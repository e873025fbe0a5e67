// kestrel-fw-sim on what the project's own tools make: a tiny model from `kestrel testmodel`
// and a rendered test flight from `kestrel synth --stream` (needs the full build, not the
// runtime-only one).
#include <gtest/gtest.h>

#include <string>

#include "fw_sim_test_support.h"

namespace kestrel::fwsim {
namespace {

using testing::RunFwSim;
using testing::ScratchDir;

TEST(FwSimOnSynth, TinyModelOnARenderedFlight) {
  ScratchDir dir;
  const std::string model = dir.File("tiny.kestrel"), stream = dir.File("test.kstream");
  const auto made = test_support::RunKestrel(dir, "testmodel --arch tiny --head lstm --input 48 --out " + model);
  ASSERT_EQ(made.exit_code, 0) << made.err;
  const auto rendered = test_support::RunKestrel(dir, "synth --out " + dir.File("scene") +
                                                          " --seed 3 --width 64 --height 48 --max-frames 12 --threads 1"
                                                          " --stream " +
                                                          stream);
  ASSERT_EQ(rendered.exit_code, 0) << rendered.err;
  const auto run = RunFwSim(dir, "--model " + model + " --stream " + stream + " --json");
  ASSERT_EQ(run.exit_code, 0) << run.err;
  const auto j = run.json();
  EXPECT_EQ(j["outcome"], "completed");
  EXPECT_GT(j["frames"].get<int>(), 0);
  EXPECT_EQ(j["poses"], j["frames"]);
  EXPECT_EQ(j["frames"], j["stream_frames"]);
  EXPECT_EQ(j["ground_truth_frames"], j["frames"]);  // synth writes the truth into every record
  EXPECT_GT(j["position_error_m_median"].get<double>(), 0);
  EXPECT_GT(j["orientation_error_deg_median"].get<double>(), 0);
  EXPECT_EQ(j["heap_allocations"], 0);
  EXPECT_EQ(j["invalid_outputs"], 0);
  EXPECT_EQ(j["frames_missing"], 0);
}

}  // namespace
}  // namespace kestrel::fwsim
