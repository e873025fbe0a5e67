#include "firmware-sim/pose_check.h"

#include <algorithm>
#include <cmath>

namespace kestrel::fwsim {

bool IsValidPose(const Pose& pose) {
  for (const float c : pose.position) {
    if (!std::isfinite(c)) return false;
  }
  double norm_squared = 0;
  for (const float q : pose.orientation) {
    if (!std::isfinite(q)) return false;
    norm_squared += double{q} * q;
  }
  return std::fabs(std::sqrt(norm_squared) - 1.0) <= kUnitTolerance && pose.orientation[0] >= 0;
}

double PositionError(const float estimate[3], const double truth[3]) {
  double sum = 0;
  for (int i = 0; i < 3; ++i) {
    const double d = double{estimate[i]} - truth[i];
    sum += d * d;
  }
  return std::sqrt(sum);
}

double OrientationErrorDeg(const float estimate[4], const double truth[4]) {
  double dot = 0, norm_estimate = 0, norm_truth = 0;
  for (int i = 0; i < 4; ++i) {
    dot += double{estimate[i]} * truth[i];
    norm_estimate += double{estimate[i]} * estimate[i];
    norm_truth += truth[i] * truth[i];
  }
  const double cosine = std::clamp(std::fabs(dot) / std::sqrt(norm_estimate * norm_truth), 0.0, 1.0);
  constexpr double kPi = 3.14159265358979323846;
  return 2.0 * std::acos(cosine) * 180.0 / kPi;
}

double Median(double* values, size_t count) {
  if (count == 0) return 0;
  const size_t middle = count / 2;
  std::nth_element(values, values + middle, values + count);
  const double upper = values[middle];
  if (count % 2 == 1) return upper;
  const double lower = *std::max_element(values, values + middle);
  return 0.5 * (lower + upper);
}

double Percentile(double* values, size_t count, double p) {
  if (count == 0) return 0;
  size_t rank = static_cast<size_t>(std::ceil(p / 100.0 * static_cast<double>(count)));
  rank = std::clamp<size_t>(rank, 1, count);
  std::nth_element(values, values + (rank - 1), values + count);
  return values[rank - 1];
}

}  // namespace kestrel::fwsim
