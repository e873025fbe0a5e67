// Activation ranges for post-training quantization: what each quantization point of the float
// network produced on real calibration frames, and the int8 scale and zero point chosen from it.
//
// Methods (docs/export.md gives the measurement behind the default):
//   min/max     the observed range: no value clips, but one outlier widens every step;
//   percentile  the range between the p-th and (100 - p)-th percentiles (only clipping, never
//               beyond min/max): rare outliers clip, the common values get finer steps;
//   mse         the clipping range that minimises the mean squared quantization error over the
//               observed values (a grid search over shrunken min/max ranges).
// No libtorch here: observers take plain float arrays.
#ifndef KESTREL_TRAINER_EXPORT_CALIBRATION_H_
#define KESTREL_TRAINER_EXPORT_CALIBRATION_H_

#include <cstddef>
#include <cstdint>
#include <random>
#include <string>
#include <vector>

namespace kestrel::exporter {

enum class CalibrationMethod { kMinMax, kPercentile, kMse };
std::string ToString(CalibrationMethod method);  // "minmax", "percentile", "mse"
CalibrationMethod ParseCalibrationMethod(const std::string& name);

// Exact min and max of everything observed, plus a uniform random sample of the values (a fixed
// number per Observe call, so every frame weighs the same) for the percentile and MSE methods.
class RangeObserver {
 public:
  static constexpr size_t kSamplesPerCall = 2048;

  explicit RangeObserver(uint64_t seed = 1) : random_(seed) {}
  void Observe(const float* values, size_t count);

  float min() const { return min_; }
  float max() const { return max_; }
  uint64_t observed() const { return observed_; }
  const std::vector<float>& sample() const { return sample_; }

 private:
  std::mt19937_64 random_;
  float min_ = 0;
  float max_ = 0;
  uint64_t observed_ = 0;
  std::vector<float> sample_;
};

struct Range {
  float lo = 0;
  float hi = 0;
};

// The clipping range of `observer` by `method`, always containing 0 (an int8 zero point exists
// for real 0, which ReLU and padding need). `percentile` is for kPercentile (e.g. 99.99).
Range ChooseRange(const RangeObserver& observer, CalibrationMethod method, double percentile);

// Asymmetric int8 quantization of [lo, hi]: scale = (hi - lo) / 255, zero point such that lo
// maps to -128 (rounded, clamped into int8). A range of width 0 gets scale 1e-8-safe values.
struct ActivationQuantization {
  float scale = 1;
  int32_t zero_point = 0;
};
ActivationQuantization QuantizeRange(const Range& range);

// Mean squared error of quantizing `values` with `q` (clipping included).
double QuantizationMse(const std::vector<float>& values, const ActivationQuantization& q);

}  // namespace kestrel::exporter

#endif  // KESTREL_TRAINER_EXPORT_CALIBRATION_H_
