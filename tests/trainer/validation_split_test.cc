// The validation split carved from a training split (trainer/data/validation_split.h): the tail
// of each recording, or named recordings whole; never a frame in both parts.
#include <gtest/gtest.h>

#include <stdexcept>
#include <string>

#include "trainer/data/validation_split.h"

namespace kestrel::data {
namespace {

// Recordings of the given lengths, frames numbered from 0 in each.
Dataset Recordings(const std::vector<std::pair<std::string, int>>& lengths) {
  Dataset d;
  d.root = "/data/scene";
  d.format = DatasetFormat::kSevenScenes;
  d.split = Split::kTrain;
  for (const auto& [name, n] : lengths) {
    for (int i = 0; i < n; ++i) {
      FrameRecord f;
      f.recording = name;
      f.frame_number = i;
      f.image = name + "/frame-" + std::to_string(i) + ".png";
      d.frames.push_back(f);
    }
  }
  return d;
}

TEST(ValidationSplitTest, TakesTheLastFractionOfEachRecording) {
  const Dataset all = Recordings({{"seq-01", 100}, {"seq-03", 41}});
  ValidationOptions options;
  options.fraction = 0.1;
  const TrainValidationSplit split = SplitValidation(all, options);
  ASSERT_EQ(split.validation.frames.size(), 10u + 5u);  // ceil(4.1) = 5
  ASSERT_EQ(split.train.frames.size(), 90u + 36u);
  EXPECT_EQ(split.validation.frames[0].recording, "seq-01");
  EXPECT_EQ(split.validation.frames[0].frame_number, 90);
  EXPECT_EQ(split.validation.frames[10].recording, "seq-03");
  EXPECT_EQ(split.validation.frames[10].frame_number, 36);
  EXPECT_EQ(split.train.frames.back().frame_number, 35);
  EXPECT_EQ(split.validation.root, all.root);
  EXPECT_EQ(split.validation.format, all.format);
}

TEST(ValidationSplitTest, HoldsOutAtLeastOneWindowAndLeavesOne) {
  const Dataset all = Recordings({{"seq-01", 60}});
  ValidationOptions options;
  options.fraction = 0.05;  // 3 frames, less than a window of 20
  options.min_frames = 20;
  EXPECT_EQ(SplitValidation(all, options).validation.frames.size(), 20u);
  options.fraction = 0.7;  // 42 frames leave 18, less than a window
  try {
    SplitValidation(all, options);
    FAIL() << "a training part shorter than a window was accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("recording 'seq-01'"), std::string::npos) << e.what();
  }
}

TEST(ValidationSplitTest, NamedRecordingsGoWhole) {
  const Dataset all = Recordings({{"seq-01", 30}, {"seq-02", 12}, {"seq-04", 30}});
  ValidationOptions options;
  options.recordings = {"seq-02"};
  const TrainValidationSplit split = SplitValidation(all, options);
  ASSERT_EQ(split.validation.frames.size(), 12u);
  for (const FrameRecord& f : split.validation.frames) EXPECT_EQ(f.recording, "seq-02");
  EXPECT_EQ(split.train.frames.size(), 60u);
  options.fraction = 0.1;  // and the tails of the others
  EXPECT_EQ(SplitValidation(all, options).validation.frames.size(), 12u + 3u + 3u);

  options.recordings = {"seq-09"};
  try {
    SplitValidation(all, options);
    FAIL() << "an unknown recording was accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("no recording 'seq-09'"), std::string::npos) << e.what();
  }
  options.fraction = 0;
  options.recordings = {"seq-01", "seq-02", "seq-04"};
  EXPECT_THROW(SplitValidation(all, options), std::invalid_argument);  // nothing left to train on
}

TEST(ValidationSplitTest, NoOptionLeavesTheSplitAsItIs) {
  const Dataset all = Recordings({{"seq-01", 30}});
  const TrainValidationSplit split = SplitValidation(all, ValidationOptions{});
  EXPECT_EQ(split.train.frames.size(), 30u);
  EXPECT_TRUE(split.validation.frames.empty());
  ValidationOptions bad;
  bad.fraction = 1.0;
  EXPECT_THROW(SplitValidation(all, bad), std::invalid_argument);
}

}  // namespace
}  // namespace kestrel::data
