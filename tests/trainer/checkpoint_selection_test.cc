// Which validated epoch best.pt holds (trainer/train/checkpoint_selection.h), and the standard
// error of the validation score that the within-error rule reads (trainer/eval/metrics.h).
#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "trainer/eval/metrics.h"
#include "trainer/train/checkpoint_selection.h"

namespace kestrel::train {
namespace {

LogRow Evaluated(int64_t epoch, double score, double se) {
  LogRow row;
  row.epoch = epoch;
  row.val_score = score;
  row.val_score_se = se;
  return row;
}

// The epochs of scores (epoch 1 first) that each rule would have best.pt hold, in order.
std::vector<int64_t> Held(ValSelection rule, const std::vector<double>& scores, double se) {
  CheckpointSelection selection(rule);
  std::vector<int64_t> held;
  for (size_t i = 0; i < scores.size(); ++i) {
    if (selection.Offer(Evaluated(int64_t(i) + 1, scores[i], se))) held.push_back(int64_t(i) + 1);
  }
  return held;
}

TEST(CheckpointSelectionTest, LowestHoldsEachNewMinimumOnly) {
  EXPECT_EQ(Held(ValSelection::kLowest, {0.9, 0.5, 0.52, 0.4, 0.41, 0.6}, 0.05), (std::vector<int64_t>{1, 2, 4}));
}

TEST(CheckpointSelectionTest, WithinErrorHoldsLaterEpochsInsideTheBand) {
  // The lowest is 0.4 (epoch 4, SE 0.05): epoch 5 (0.41) is inside its band, epoch 6 (0.6) is
  // not; epoch 3 (0.52) was inside epoch 2's band (0.5 + 0.05).
  EXPECT_EQ(Held(ValSelection::kWithinError, {0.9, 0.5, 0.52, 0.4, 0.41, 0.6}, 0.05),
            (std::vector<int64_t>{1, 2, 3, 4, 5}));
  // With no standard error the rule is the lowest.
  EXPECT_EQ(Held(ValSelection::kWithinError, {0.9, 0.5, 0.52, 0.4, 0.41, 0.6}, 0.0), (std::vector<int64_t>{1, 2, 4}));
}

TEST(CheckpointSelectionTest, BandIsTheLowestRowsError) {
  CheckpointSelection selection(ValSelection::kWithinError);
  EXPECT_TRUE(selection.Offer(Evaluated(1, 0.5, 0.01)));
  // Its own error is large, but the band around the lowest (0.5 + 0.01) decides.
  EXPECT_FALSE(selection.Offer(Evaluated(2, 0.52, 0.5)));
  EXPECT_EQ(selection.held()->epoch, 1);
  EXPECT_TRUE(selection.Offer(Evaluated(3, 0.505, 0.5)));  // inside it
  // A log without val_score_se (an older trainer): no band.
  CheckpointSelection old_log(ValSelection::kWithinError);
  EXPECT_TRUE(old_log.Offer(Evaluated(1, 0.5, kNotMeasured)));
  EXPECT_FALSE(old_log.Offer(Evaluated(2, 0.501, kNotMeasured)));
}

TEST(CheckpointSelectionTest, NeverHoldsTheUntrainedNetworkOrAnUnmeasuredRow) {
  CheckpointSelection selection(ValSelection::kWithinError);
  EXPECT_FALSE(selection.Offer(Evaluated(0, 0.1, 0.05)));
  EXPECT_FALSE(selection.Offer(Evaluated(1, kNotMeasured, 0.05)));
  EXPECT_FALSE(selection.held().has_value());
  EXPECT_EQ(selection.evaluations_since_lowest(), 0);
}

TEST(CheckpointSelectionTest, EarlyStoppingCountsFromTheLowestUnderEitherRule) {
  for (ValSelection rule : {ValSelection::kLowest, ValSelection::kWithinError}) {
    CheckpointSelection selection(rule);
    for (int64_t epoch = 1; epoch <= 3; ++epoch) selection.Offer(Evaluated(epoch, 1.0 / double(epoch), 0.5));
    EXPECT_EQ(selection.evaluations_since_lowest(), 0);
    selection.Offer(Evaluated(4, 0.34, 0.5));  // inside the band (1/3 + 0.5), not lower
    selection.Offer(Evaluated(5, 0.9, 0.5));   // outside it
    EXPECT_EQ(selection.evaluations_since_lowest(), 2) << ToString(rule);
    EXPECT_EQ(selection.lowest()->epoch, 3);
    EXPECT_EQ(selection.held()->epoch, rule == ValSelection::kLowest ? 3 : 4);
  }
}

TEST(CheckpointSelectionTest, RuleNamesRoundTrip) {
  for (ValSelection rule : {ValSelection::kLowest, ValSelection::kWithinError}) {
    EXPECT_EQ(ParseValSelection(ToString(rule)), rule);
  }
  EXPECT_THROW(ParseValSelection("best"), std::invalid_argument);
}

}  // namespace
}  // namespace kestrel::train

namespace kestrel::eval {
namespace {

ErrorSummary Reference() {
  ErrorSummary reference;
  reference.median_position_m = 1;
  reference.median_orientation_deg = 10;
  return reference;
}

TEST(SelectionScoreStandardErrorTest, ZeroWhenEveryFrameIsAlike) {
  const std::vector<FrameError> same(30, FrameError{0.3, 4});
  EXPECT_EQ(SelectionScoreStandardError(same, Reference()), 0);
  EXPECT_EQ(SelectionScoreStandardError({FrameError{0.3, 4}}, Reference()), 0);
}

TEST(SelectionScoreStandardErrorTest, ShrinksWithMoreFramesAndRepeats) {
  // Errors spread evenly over [0, 1) m and [0, 10) deg: a score of about 0.5 + 0.5.
  auto spread = [](int n) {
    std::vector<FrameError> errors;
    for (int i = 0; i < n; ++i) errors.push_back({double(i) / n, 10.0 * double((i * 7) % n) / n});
    return errors;
  };
  const double few = SelectionScoreStandardError(spread(40), Reference());
  const double many = SelectionScoreStandardError(spread(640), Reference());
  EXPECT_GT(few, 0.05);
  EXPECT_LT(few, 0.2);
  // 16 x the frames: a quarter of the error, within the bootstrap's own noise.
  EXPECT_NEAR(many / few, 0.25, 0.08);
  EXPECT_EQ(SelectionScoreStandardError(spread(40), Reference()), few);
}

}  // namespace
}  // namespace kestrel::eval
