#include "tools/synth/flight.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <unsupported/Eigen/Splines>

#include "tools/synth/random.h"

namespace kestrel::synth {
namespace {

using Eigen::Vector3d;

constexpr double kStep = 0.25;  // route sampling (m)
constexpr double kGravity = 9.81;
constexpr double kDeg = M_PI / 180.0;

double WrapAngle(double a) { return std::remainder(a, 2.0 * M_PI); }

// A path as a dense polyline with its arc length, evaluated by arc length. Beyond its ends it
// continues straight along the end segments (for the look-ahead near the end).
class Route {
 public:
  void Add(const Vector3d& p) {
    if (!points_.empty()) {
      const double d = (p - points_.back()).norm();
      if (d < 1e-9) return;
      arc_.push_back(arc_.back() + d);
    } else {
      arc_.push_back(0.0);
    }
    points_.push_back(p);
  }
  void AddSegment(const Vector3d& from, const Vector3d& to) {
    const int steps = std::max(1, static_cast<int>(std::ceil((to - from).norm() / kStep)));
    for (int i = 0; i <= steps; ++i) Add(from + (to - from) * (static_cast<double>(i) / steps));
  }
  // An arc of the circle of `radius` around `centre` (at height z) from angle a0 to a1.
  void AddArc(const Eigen::Vector2d& centre, double radius, double a0, double a1, double z) {
    const int steps = std::max(2, static_cast<int>(std::ceil(std::abs(a1 - a0) * radius / kStep)));
    for (int i = 0; i <= steps; ++i) {
      const double a = a0 + (a1 - a0) * static_cast<double>(i) / steps;
      Add(Vector3d(centre.x() + radius * std::cos(a), centre.y() + radius * std::sin(a), z));
    }
  }
  double length() const { return arc_.empty() ? 0.0 : arc_.back(); }

  Vector3d At(double s) const {
    if (points_.size() < 2) throw std::logic_error("Route::At on a route of fewer than two points");
    size_t i = 0;
    if (s <= 0.0) {
      i = 0;
    } else if (s >= length()) {
      i = points_.size() - 2;
    } else {
      i = static_cast<size_t>(std::upper_bound(arc_.begin(), arc_.end(), s) - arc_.begin()) - 1;
    }
    const double t = (s - arc_[i]) / (arc_[i + 1] - arc_[i]);
    return points_[i] + t * (points_[i + 1] - points_[i]);
  }

  void Rotate(double angle) {
    const Eigen::Matrix3d r = Eigen::AngleAxisd(angle, Vector3d::UnitZ()).toRotationMatrix();
    for (Vector3d& p : points_) p = r * p;
  }

 private:
  std::vector<Vector3d> points_;
  std::vector<double> arc_;
};

// Slow random motion of one attitude angle: three sinusoids of 0.03 to 0.15 Hz, |value| <= amplitude.
class Wobble {
 public:
  Wobble(Random& rng, double amplitude) {
    double total = 0.0;
    for (int k = 0; k < 3; ++k) {
      weight_[k] = rng.Uniform(0.5, 1.0);
      frequency_[k] = rng.Uniform(0.03, 0.15);
      phase_[k] = rng.Uniform(0.0, 2.0 * M_PI);
      total += weight_[k];
    }
    for (double& w : weight_) w *= amplitude / total;
  }
  double At(double t) const {
    double sum = 0.0;
    for (int k = 0; k < 3; ++k) sum += weight_[k] * std::sin(2.0 * M_PI * frequency_[k] * t + phase_[k]);
    return sum;
  }

 private:
  double weight_[3];
  double frequency_[3];
  double phase_[3];
};

// Boustrophedon lanes along x over [-h, h]^2 (the y positions shifted by `offset` spacings),
// joined by half circles outside the area.
Route Lanes(const FlightOptions& o, const FlightVariant& v, double z) {
  const double h = 0.5 * o.area_size;
  const double run = 10.0;  // straight flight beyond the area before turning
  const double spacing = o.area_size / (o.lanes - 1);
  std::vector<double> ys;
  for (double y = -h + v.lane_offset * spacing; y <= h + 1e-9; y += spacing) ys.push_back(y);
  if (ys.empty()) throw std::invalid_argument("lanes: no lane fits the area");
  Route route;
  for (size_t k = 0; k < ys.size(); ++k) {
    const bool east = k % 2 == 0;
    const double x0 = east ? -h - run : h + run;
    route.AddSegment(Vector3d(x0, ys[k], z), Vector3d(-x0, ys[k], z));
    if (k + 1 == ys.size()) break;
    const double r = 0.5 * (ys[k + 1] - ys[k]);
    const Eigen::Vector2d centre(-x0, ys[k] + r);
    // Turn left at the east end (counter-clockwise), right at the west end.
    route.AddArc(centre, r, -0.5 * M_PI, east ? 0.5 * M_PI : -1.5 * M_PI, z);
  }
  return route;
}

Route Waypoints(const FlightOptions& o, Random& rng, double z) {
  if (o.waypoints < 2) throw std::invalid_argument("waypoints: need at least 2, got " + std::to_string(o.waypoints));
  const double h = 0.4 * o.area_size;
  Eigen::Matrix3Xd points(3, o.waypoints);
  for (int i = 0; i < o.waypoints; ++i) {
    // Successive waypoints at least 30% of the area apart, so the path crosses the city.
    Vector3d p;
    for (int tries = 0; tries < 100; ++tries) {
      p = Vector3d(rng.Uniform(-h, h), rng.Uniform(-h, h), z + rng.Uniform(-5.0, 10.0));
      if (i == 0 || (p - points.col(i - 1)).head<2>().norm() > 0.3 * o.area_size) break;
    }
    points.col(i) = p;
  }
  // An interpolating cubic B-spline over chord-length knots (Eigen's spline fitting).
  Eigen::RowVectorXd knots;
  Eigen::ChordLengths(points, knots);
  const Eigen::Spline3d spline = Eigen::SplineFitting<Eigen::Spline3d>::Interpolate(points, 3, knots);
  double chord = 0.0;
  for (int i = 1; i < o.waypoints; ++i) chord += (points.col(i) - points.col(i - 1)).norm();
  const int samples = static_cast<int>(std::ceil(4.0 * chord / kStep));
  Route route;
  for (int i = 0; i <= samples; ++i) {
    Vector3d p = spline(static_cast<double>(i) / samples);
    p.z() = std::max(p.z(), 5.0);  // the spline may overshoot downwards between waypoints
    route.Add(p);
  }
  return route;
}

}  // namespace

bool ParsePathType(const std::string& name, PathType* type) {
  for (const PathType t : {PathType::kLanes, PathType::kCrossLanes, PathType::kOrbit, PathType::kWaypoints}) {
    if (name == PathTypeName(t)) {
      *type = t;
      return true;
    }
  }
  return false;
}

std::string PathTypeName(PathType type) {
  switch (type) {
    case PathType::kLanes:
      return "lanes";
    case PathType::kCrossLanes:
      return "cross-lanes";
    case PathType::kOrbit:
      return "orbit";
    case PathType::kWaypoints:
      return "waypoints";
  }
  return "?";
}

Eigen::Quaterniond CameraAttitude(double yaw, double pitch, double roll) {
  Eigen::Matrix3d looking_east;  // columns: camera x (right) = south, y (down) = -z, z (forward) = east
  looking_east << 0, 0, 1, -1, 0, 0, 0, -1, 0;
  const Eigen::Matrix3d r = Eigen::AngleAxisd(yaw, Vector3d::UnitZ()).toRotationMatrix() * looking_east *
                            Eigen::AngleAxisd(-pitch, Vector3d::UnitX()).toRotationMatrix() *
                            Eigen::AngleAxisd(roll, Vector3d::UnitZ()).toRotationMatrix();
  return geometry::CanonicalQuaternion(Eigen::Quaterniond(r));
}

FlightSequence Fly(PathType type, const FlightOptions& o, const FlightVariant& v) {
  if (!(o.speed > 0.0) || !(o.frame_rate > 0.0) || !(o.area_size > 0.0) || !(o.look_ahead > 0.0)) {
    throw std::invalid_argument("flight: speed, frame rate, area size and look-ahead must be positive");
  }
  if (o.lanes < 2) throw std::invalid_argument("flight: " + std::to_string(o.lanes) + " lanes (at least 2)");
  Random rng = Random(v.seed).Fork(static_cast<uint64_t>(type));
  const double z = o.altitude + v.altitude_offset;
  if (!(z > 1.0)) throw std::invalid_argument("flight: altitude " + std::to_string(z) + " m is below 1 m");
  Route route;
  bool look_at_centre = false;
  Vector3d target = Vector3d::Zero();
  switch (type) {
    case PathType::kLanes:
      route = Lanes(o, v, z);
      break;
    case PathType::kCrossLanes:
      route = Lanes(o, v, z);
      route.Rotate(0.5 * M_PI);
      break;
    case PathType::kOrbit: {
      const double radius = 0.45 * o.area_size * v.radius_scale;
      const double start = rng.Uniform(0.0, 2.0 * M_PI);
      route.AddArc(Eigen::Vector2d::Zero(), radius, start, start + 2.0 * M_PI, z + 10.0);
      look_at_centre = true;
      target = Vector3d(0.0, 0.0, 0.25 * o.altitude);
      break;
    }
    case PathType::kWaypoints:
      route = Waypoints(o, rng, z);
      break;
  }
  const Wobble yaw_jitter(rng, o.yaw_jitter_deg * kDeg);
  const Wobble pitch_jitter(rng, o.pitch_jitter_deg * kDeg);
  const Wobble roll_jitter(rng, o.roll_jitter_deg * kDeg);
  const auto tangent_heading = [&](double s) {
    const Vector3d d = route.At(s + 1.0) - route.At(s - 1.0);
    return std::atan2(d.y(), d.x());
  };
  // Bank of a coordinated turn, averaged over +-0.75 s so that it eases in and out.
  const auto bank = [&](double s) {
    double sum = 0.0;
    constexpr int kSamples = 7;
    for (int k = 0; k < kSamples; ++k) {
      const double at = s + o.speed * 0.75 * (2.0 * k / (kSamples - 1) - 1.0);
      const double curvature = WrapAngle(tangent_heading(at + 2.0) - tangent_heading(at - 2.0)) / 4.0;
      sum += -std::atan(o.speed * o.speed * curvature / kGravity);  // left turn: left side down
    }
    return sum / kSamples;
  };

  FlightSequence frames;
  const double spacing = o.speed / o.frame_rate;
  for (int i = 0; i * spacing <= route.length() + 1e-9; ++i) {
    const double s = i * spacing;
    const double t = i / o.frame_rate;
    const Vector3d p = route.At(s);
    double yaw = 0.0, pitch = 0.0, roll = 0.0;
    if (look_at_centre) {
      const Vector3d d = target - p;
      yaw = std::atan2(d.y(), d.x());
      pitch = std::atan2(-d.z(), d.head<2>().norm());
    } else {
      const Vector3d d = route.At(s + o.look_ahead) - p;
      yaw = std::atan2(d.y(), d.x());
      pitch = o.pitch_deg * kDeg;
      if (o.bank) roll = bank(s);
    }
    FlightFrame frame;
    frame.timestamp_us = std::llround(i * 1e6 / o.frame_rate);
    frame.pose.position = p;
    frame.pose.orientation =
        CameraAttitude(yaw + yaw_jitter.At(t), pitch + pitch_jitter.At(t), roll + roll_jitter.At(t));
    frames.push_back(frame);
  }
  return frames;
}

}  // namespace kestrel::synth
