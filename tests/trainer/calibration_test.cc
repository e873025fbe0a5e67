// Activation range methods (trainer/export/calibration.h) on distributions with known answers.
#include "trainer/export/calibration.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <vector>

namespace kestrel::exporter {
namespace {

RangeObserver Observe(const std::vector<float>& values) {
  RangeObserver observer;
  for (size_t i = 0; i < values.size(); i += 1000) {
    observer.Observe(values.data() + i, std::min<size_t>(1000, values.size() - i));
  }
  return observer;
}

// Half-normal post-ReLU activations with one far outlier.
std::vector<float> ReluWithOutlier() {
  std::mt19937 rng(3);
  std::normal_distribution<float> normal(0.0f, 1.0f);
  std::vector<float> values(200000);
  for (float& v : values) v = std::max(0.0f, normal(rng));
  values[12345] = 60.0f;
  return values;
}

TEST(Calibration, MinMaxIsTheObservedRange) {
  const RangeObserver o = Observe({-0.5f, 0.25f, 3.0f, 1.0f});
  const Range r = ChooseRange(o, CalibrationMethod::kMinMax, 99.99);
  EXPECT_EQ(r.lo, -0.5f);
  EXPECT_EQ(r.hi, 3.0f);
  EXPECT_EQ(o.observed(), 4u);
}

TEST(Calibration, RangesAlwaysHoldZero) {
  const RangeObserver positive = Observe({1.0f, 2.0f, 3.0f});
  for (CalibrationMethod m : {CalibrationMethod::kMinMax, CalibrationMethod::kPercentile, CalibrationMethod::kMse}) {
    const Range r = ChooseRange(positive, m, 99.0);
    EXPECT_EQ(r.lo, 0.0f) << ToString(m);
    EXPECT_GT(r.hi, 0.0f) << ToString(m);
  }
}

// One outlier sets min/max's step; clipping it gives the other 199,999 values a 15x finer step.
TEST(Calibration, PercentileClipsAnOutlierForTheBulksSake) {
  std::vector<float> values = ReluWithOutlier();
  const RangeObserver o = Observe(values);
  const Range minmax = ChooseRange(o, CalibrationMethod::kMinMax, 99.99);
  const Range percentile = ChooseRange(o, CalibrationMethod::kPercentile, 99.99);
  EXPECT_EQ(minmax.hi, 60.0f);
  // The 99.99th percentile of a half-normal is about 3.9.
  EXPECT_GT(percentile.hi, 3.0f);
  EXPECT_LT(percentile.hi, 5.0f);
  values.erase(values.begin() + 12345);
  EXPECT_LT(QuantizationMse(values, QuantizeRange(percentile)), QuantizationMse(values, QuantizeRange(minmax)) / 50);
}

// A heavy (Laplace) tail: the MSE search clips part of it and beats min/max on every value.
TEST(Calibration, MseClipsAHeavyTailAndLowersTheError) {
  std::mt19937 rng(8);
  std::exponential_distribution<float> exponential(1.0f);
  std::vector<float> values(200000);
  for (size_t i = 0; i < values.size(); ++i) values[i] = (i % 2 ? 1.0f : -1.0f) * exponential(rng);
  const RangeObserver o = Observe(values);
  const Range minmax = ChooseRange(o, CalibrationMethod::kMinMax, 99.99);
  const Range mse = ChooseRange(o, CalibrationMethod::kMse, 99.99);
  EXPECT_LT(mse.hi, 0.9f * minmax.hi);
  EXPECT_GT(mse.lo, 0.9f * minmax.lo);
  EXPECT_LT(QuantizationMse(values, QuantizeRange(mse)), 0.9 * QuantizationMse(values, QuantizeRange(minmax)));
}

TEST(Calibration, QuantizedZeroIsExact) {
  for (const Range r : {Range{0.0f, 2.55f}, Range{-1.0f, 1.0f}, Range{-3.0f, 0.5f}}) {
    const ActivationQuantization q = QuantizeRange(r);
    EXPECT_GE(q.zero_point, -128);
    EXPECT_LE(q.zero_point, 127);
    EXPECT_NEAR(q.scale, (r.hi - r.lo) / 255.0f, 1e-7f);
  }
  EXPECT_EQ(QuantizeRange(Range{0.0f, 2.55f}).zero_point, -128);
  EXPECT_GT(QuantizeRange(Range{0.0f, 0.0f}).scale, 0.0f);  // an all-zero tensor still gets a scale
}

TEST(Calibration, ParsesMethodNames) {
  EXPECT_EQ(ParseCalibrationMethod("mse"), CalibrationMethod::kMse);
  EXPECT_EQ(ToString(ParseCalibrationMethod("percentile")), "percentile");
  EXPECT_THROW(ParseCalibrationMethod("kl"), std::invalid_argument);
  EXPECT_THROW(ChooseRange(Observe({1.0f}), CalibrationMethod::kPercentile, 20.0), std::invalid_argument);
}

}  // namespace
}  // namespace kestrel::exporter
