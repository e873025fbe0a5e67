// Helpers of the import tests (colmap_import_test.cc, video_import_test.cc).
#ifndef KESTREL_TESTS_TRAINER_IMPORT_TEST_SUPPORT_H_
#define KESTREL_TESTS_TRAINER_IMPORT_TEST_SUPPORT_H_

#include <Eigen/Geometry>
#include <algorithm>

namespace kestrel::testing {

// Largest coefficient difference of two rotations (either sign): acos-based angles cannot
// resolve below ~1e-6 deg.
inline double QuaternionDiff(const Eigen::Quaterniond& a, const Eigen::Quaterniond& b) {
  return std::min((a.coeffs() - b.coeffs()).cwiseAbs().maxCoeff(), (a.coeffs() + b.coeffs()).cwiseAbs().maxCoeff());
}

}  // namespace kestrel::testing

#endif  // KESTREL_TESTS_TRAINER_IMPORT_TEST_SUPPORT_H_
