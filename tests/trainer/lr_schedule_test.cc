// The learning-rate schedules (trainer/train/lr_schedule.h) and the presets (presets.h).
#include <gtest/gtest.h>

#include <cmath>

#include "trainer/train/lr_schedule.h"
#include "trainer/train/presets.h"

namespace kestrel::train {
namespace {

TrainConfig Scheduled(LrSchedule schedule) {
  TrainConfig c;
  c.learning_rate = 1e-3;
  c.epochs = 10;
  c.lr_schedule = schedule;
  return c;
}

TEST(LrScheduleTest, ConstantIsTheBaseRate) {
  const TrainConfig c = Scheduled(LrSchedule::kConstant);
  for (int64_t step : {0, 5, 99, 1000}) EXPECT_DOUBLE_EQ(LearningRateAt(c, step, 10), 1e-3);
}

TEST(LrScheduleTest, WarmUpRisesLinearlyToTheBaseRate) {
  TrainConfig c = Scheduled(LrSchedule::kConstant);
  c.lr_warmup_steps = 4;
  EXPECT_DOUBLE_EQ(LearningRateAt(c, 0, 10), 0.25e-3);
  EXPECT_DOUBLE_EQ(LearningRateAt(c, 2, 10), 0.75e-3);
  EXPECT_DOUBLE_EQ(LearningRateAt(c, 3, 10), 1e-3);
  EXPECT_DOUBLE_EQ(LearningRateAt(c, 4, 10), 1e-3);
}

TEST(LrScheduleTest, CosineGoesFromTheBaseToTheFinalRatioAtTheLastStep) {
  TrainConfig c = Scheduled(LrSchedule::kCosine);
  c.lr_final_ratio = 0.01;
  c.lr_warmup_steps = 10;
  const int64_t steps_per_epoch = 10;                              // 100 steps: 0..99
  EXPECT_DOUBLE_EQ(LearningRateAt(c, 9, steps_per_epoch), 1e-3);   // end of the warm-up
  EXPECT_DOUBLE_EQ(LearningRateAt(c, 10, steps_per_epoch), 1e-3);  // start of the decay
  EXPECT_NEAR(LearningRateAt(c, 99, steps_per_epoch), 1e-5, 1e-15);
  // Half way through the decay: the mean of the two ends.
  const double middle = LearningRateAt(c, 10 + 89 / 2, steps_per_epoch);
  EXPECT_NEAR(middle, 0.5 * (1e-3 + 1e-5), 2e-5);
  for (int64_t s = 10; s < 99; ++s) EXPECT_GT(LearningRateAt(c, s, 10), LearningRateAt(c, s + 1, 10)) << s;
  EXPECT_NEAR(LearningRateAt(c, 500, steps_per_epoch), 1e-5, 1e-15);  // a resumed run past its horizon
}

TEST(LrScheduleTest, StepDecaysEveryNEpochs) {
  TrainConfig c = Scheduled(LrSchedule::kStep);
  c.lr_step_epochs = 3;
  c.lr_step_gamma = 0.5;
  EXPECT_DOUBLE_EQ(LearningRateAt(c, 29, 10), 1e-3);
  EXPECT_DOUBLE_EQ(LearningRateAt(c, 30, 10), 0.5e-3);
  EXPECT_DOUBLE_EQ(LearningRateAt(c, 65, 10), 0.25e-3);
}

TEST(LrScheduleTest, BadSettingsAreRejectedByName) {
  TrainConfig c = Scheduled(LrSchedule::kCosine);
  c.data = "/data";
  c.lr_final_ratio = 2;
  try {
    Validate(c);
    FAIL() << "lr_final_ratio 2 accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("lr_final_ratio"), std::string::npos) << e.what();
  }
  EXPECT_THROW(ApplyJson(TrainConfig{}, {{"lr_schedule", "exponential"}}, "run.json"), std::invalid_argument);
  EXPECT_EQ(ApplyJson(TrainConfig{}, {{"lr_schedule", "step"}}, "run.json").lr_schedule, LrSchedule::kStep);
}

TEST(PresetTest, EveryPresetIsAValidConfigAndUnknownNamesAreListed) {
  for (const std::string& name : PresetNames()) {
    TrainConfig c = ApplyJson(TrainConfig{}, PresetSettings(name), "preset " + name);
    c.data = "/data";
    EXPECT_NO_THROW(Validate(c)) << name;
    EXPECT_FALSE(PresetSummary(name).empty());
  }
  const TrainConfig cpu = ApplyJson(TrainConfig{}, PresetSettings("cpu"), "preset cpu");
  EXPECT_EQ(cpu.lr_schedule, LrSchedule::kCosine);
  EXPECT_GT(cpu.val_fraction, 0);
  try {
    PresetSettings("gpu9000");
    FAIL() << "unknown preset accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("cpu"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace kestrel::train
