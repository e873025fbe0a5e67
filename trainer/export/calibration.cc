#include "trainer/export/calibration.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

namespace kestrel::exporter {
namespace {

// Values the MSE search evaluates per candidate (a random subset of the sample keeps the grid
// search cheap; 64k values resolve the error to far better than the grid's step).
constexpr size_t kMseValues = 1 << 16;
constexpr int kMseCandidates = 96;
constexpr float kMseSmallestFraction = 0.2f;  // the search shrinks the range down to 20% of min/max

float Quantile(std::vector<float> sorted_copy, double q) {
  if (sorted_copy.empty()) return 0;
  std::sort(sorted_copy.begin(), sorted_copy.end());
  const double position = q * double(sorted_copy.size() - 1);
  const size_t below = static_cast<size_t>(std::floor(position));
  const size_t above = std::min(below + 1, sorted_copy.size() - 1);
  const double t = position - double(below);
  return static_cast<float>(sorted_copy[below] * (1 - t) + sorted_copy[above] * t);
}

}  // namespace

std::string ToString(CalibrationMethod method) {
  switch (method) {
    case CalibrationMethod::kMinMax:
      return "minmax";
    case CalibrationMethod::kPercentile:
      return "percentile";
    case CalibrationMethod::kMse:
      return "mse";
  }
  return "?";
}

CalibrationMethod ParseCalibrationMethod(const std::string& name) {
  if (name == "minmax") return CalibrationMethod::kMinMax;
  if (name == "percentile") return CalibrationMethod::kPercentile;
  if (name == "mse") return CalibrationMethod::kMse;
  throw std::invalid_argument("unknown calibration method '" + name + "' (minmax, percentile, mse)");
}

void RangeObserver::Observe(const float* values, size_t count) {
  if (count == 0) return;
  float lo = observed_ == 0 ? values[0] : min_;
  float hi = observed_ == 0 ? values[0] : max_;
  for (size_t i = 0; i < count; ++i) {
    lo = std::min(lo, values[i]);
    hi = std::max(hi, values[i]);
  }
  min_ = lo;
  max_ = hi;
  observed_ += count;
  std::uniform_int_distribution<size_t> index(0, count - 1);
  for (size_t i = 0; i < std::min(count, kSamplesPerCall); ++i) {
    sample_.push_back(count <= kSamplesPerCall ? values[i] : values[index(random_)]);
  }
}

ActivationQuantization QuantizeRange(const Range& range) {
  const float lo = std::min(range.lo, 0.0f);
  const float hi = std::max(range.hi, 0.0f);
  ActivationQuantization q;
  // A tensor that is identically 0 still needs a positive scale; any will do.
  q.scale = hi - lo > 0 ? (hi - lo) / 255.0f : 1.0f / 255.0f;
  const double zero_point = std::round(-128.0 - double(lo) / q.scale);
  q.zero_point = static_cast<int32_t>(std::clamp(zero_point, -128.0, 127.0));
  return q;
}

double QuantizationMse(const std::vector<float>& values, const ActivationQuantization& q) {
  if (values.empty()) return 0;
  double sum = 0;
  for (float v : values) {
    const double level = std::clamp(std::round(double(v) / q.scale) + q.zero_point, -128.0, 127.0);
    const double error = (level - q.zero_point) * q.scale - v;
    sum += error * error;
  }
  return sum / double(values.size());
}

Range ChooseRange(const RangeObserver& observer, CalibrationMethod method, double percentile) {
  const Range full{std::min(observer.min(), 0.0f), std::max(observer.max(), 0.0f)};
  if (observer.sample().empty() || method == CalibrationMethod::kMinMax) return full;
  if (method == CalibrationMethod::kPercentile) {
    if (!(percentile > 50 && percentile <= 100)) {
      throw std::invalid_argument("calibration percentile " + std::to_string(percentile) + " must lie in (50, 100]");
    }
    const float lo = full.lo < 0 ? Quantile(observer.sample(), 1.0 - percentile / 100.0) : 0.0f;
    const float hi = full.hi > 0 ? Quantile(observer.sample(), percentile / 100.0) : 0.0f;
    return {std::clamp(std::min(lo, 0.0f), full.lo, 0.0f), std::clamp(std::max(hi, 0.0f), 0.0f, full.hi)};
  }
  // MSE: shrink both ends by the same fraction of the min/max range and keep the best.
  std::vector<float> values = observer.sample();
  if (values.size() > kMseValues) {
    std::mt19937_64 random(values.size());
    std::shuffle(values.begin(), values.end(), random);
    values.resize(kMseValues);
  }
  Range best = full;
  double best_error = std::numeric_limits<double>::infinity();
  for (int i = 0; i < kMseCandidates; ++i) {
    const float fraction = 1.0f - (1.0f - kMseSmallestFraction) * float(i) / float(kMseCandidates - 1);
    const Range candidate{full.lo * fraction, full.hi * fraction};
    const double error = QuantizationMse(values, QuantizeRange(candidate));
    if (error < best_error) {
      best_error = error;
      best = candidate;
    }
  }
  return best;
}

}  // namespace kestrel::exporter
