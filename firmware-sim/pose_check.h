// Pose checks and errors in plain C++ (firmware-sim links nothing but the runtime), following
// docs/architecture.md's conventions: position error |c1 - c2|; orientation error
// 2 acos(clamp(|<q1, q2>|, 0, 1)) in degrees, both quaternions normalised first.
#ifndef KESTREL_FIRMWARE_SIM_POSE_CHECK_H_
#define KESTREL_FIRMWARE_SIM_POSE_CHECK_H_

#include <cstddef>

#include "kestrel/session.h"

namespace kestrel::fwsim {

// What the simulator accepts as an output: a finite position and a finite quaternion whose norm
// is within kUnitTolerance of 1 with w >= 0 (the runtime's sign convention).
constexpr double kUnitTolerance = 1e-5;
bool IsValidPose(const Pose& pose);

double PositionError(const float estimate[3], const double truth[3]);
double OrientationErrorDeg(const float estimate[4], const double truth[4]);

// Median of `count` values (the mean of the two middle ones for an even count); reorders them.
// 0 for none.
double Median(double* values, size_t count);
// Nearest-rank percentile: the value at rank ceil(p / 100 * count) in increasing order;
// reorders them. 0 for none.
double Percentile(double* values, size_t count, double p);

}  // namespace kestrel::fwsim

#endif  // KESTREL_FIRMWARE_SIM_POSE_CHECK_H_
