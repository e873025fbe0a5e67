#include "tools/synth/extra_views.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

#include "tools/synth/random.h"

namespace kestrel::synth {
namespace {

constexpr double kDeg = M_PI / 180.0;
constexpr int kTries = 1000;

void CheckRange(const char* what, double lo, double hi) {
  if (!(lo <= hi)) {
    throw std::invalid_argument(std::string("extra views: ") + what + " range [" + std::to_string(lo) + ", " +
                                std::to_string(hi) + "] is empty");
  }
}

// The camera's heading: the direction of its optical axis seen from above.
double Heading(const geometry::CameraPose& pose) {
  const Eigen::Vector3d forward = pose.orientation.normalized() * Eigen::Vector3d::UnitZ();
  return std::atan2(forward.y(), forward.x());
}

bool Free(const Eigen::Vector3d& camera, const std::vector<Aabb>& keep_away) {
  if (!(camera.z() > 1.0)) return false;
  const Eigen::Vector3f p = camera.cast<float>();
  return std::none_of(keep_away.begin(), keep_away.end(), [&](const Aabb& box) { return box.Contains(p); });
}

}  // namespace

void CheckExtraViewOptions(const ExtraViewOptions& o) {
  if (o.views < 0) throw std::invalid_argument("extra views: " + std::to_string(o.views) + " views (at least 0)");
  if (o.run < 1) throw std::invalid_argument("extra views: runs of " + std::to_string(o.run) + " frames (at least 1)");
  CheckRange("lateral", 0.0, o.lateral_m);
  CheckRange("along", 0.0, o.along_m);
  CheckRange("altitude", o.altitude_min_m, o.altitude_max_m);
  CheckRange("pitch", o.pitch_min_deg, o.pitch_max_deg);
  CheckRange("roll", 0.0, o.roll_deg);
  CheckRange("yaw", 0.0, o.yaw_deg);
}

std::vector<FlightSequence> PlanExtraViews(const ExtraViewOptions& o, const std::vector<FlightSequence>& training,
                                           const Scene& scene, float keep_out_margin, uint64_t seed) {
  CheckExtraViewOptions(o);
  std::vector<FlightSequence> runs;
  if (o.views == 0) return runs;
  std::vector<Aabb> keep_away;
  keep_away.reserve(scene.shapes().size());
  for (const Shape& shape : scene.shapes()) keep_away.push_back(Bounds(shape).Expanded(keep_out_margin));
  Random rng = Random(seed).Fork(300);
  for (int left = o.views; left > 0; left -= static_cast<int>(runs.back().size())) {
    const int length = std::min(o.run, left);
    // Where a run of `length` fits: (sequence, first frame), uniformly over all of them.
    int places = 0;
    for (const FlightSequence& s : training) places += std::max(0, static_cast<int>(s.size()) - length + 1);
    if (places == 0) {
      throw std::invalid_argument("extra views: no training flight has " + std::to_string(length) + " frames");
    }
    FlightSequence run;
    for (int tries = 0; run.empty(); ++tries) {
      if (tries == kTries) {
        throw std::runtime_error("extra views: no free pose around the training flights after " +
                                 std::to_string(kTries) + " draws (narrow the ranges or lower the keep-out margin)");
      }
      int place = rng.UniformInt(0, places - 1);
      size_t sequence = 0;
      while (place >= static_cast<int>(training[sequence].size()) - length + 1) {
        place -= std::max(0, static_cast<int>(training[sequence].size()) - length + 1);
        ++sequence;
      }
      const double across = rng.Uniform(-o.lateral_m, o.lateral_m);
      const double along = rng.Uniform(-o.along_m, o.along_m);
      const double up = rng.Uniform(o.altitude_min_m, o.altitude_max_m);
      const double yaw = rng.Uniform(-o.yaw_deg, o.yaw_deg) * kDeg;
      const double pitch = rng.Uniform(o.pitch_min_deg, o.pitch_max_deg) * kDeg;
      const double roll = rng.Uniform(-o.roll_deg, o.roll_deg) * kDeg;
      for (int i = 0; i < length; ++i) {
        const FlightFrame& flown = training[sequence][place + i];
        const double heading = Heading(flown.pose);
        const Eigen::Vector3d ahead(std::cos(heading), std::sin(heading), 0.0);
        const Eigen::Vector3d left_of(-ahead.y(), ahead.x(), 0.0);
        FlightFrame frame;
        frame.timestamp_us = flown.timestamp_us - training[sequence][place].timestamp_us;
        frame.pose.position = flown.pose.position + along * ahead + across * left_of + Eigen::Vector3d(0, 0, up);
        frame.pose.orientation = CameraAttitude(heading + yaw, pitch, roll);
        if (!Free(frame.pose.position, keep_away)) {
          run.clear();
          break;
        }
        run.push_back(frame);
      }
    }
    runs.push_back(std::move(run));
  }
  return runs;
}

}  // namespace kestrel::synth
