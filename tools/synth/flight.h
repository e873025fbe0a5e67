// Flight paths over the synthetic city, sampled at the camera's frame rate: survey lanes
// (east-west or north-south), an orbit looking at the centre, or a smooth spline through
// random waypoints, flown at constant speed. The camera heading follows the path a little ahead
// (look-ahead), the camera is pitched down by a gimbal angle, the body banks into turns as a
// multirotor does, and slow random yaw / pitch / roll jitter keeps the attitudes varied.
//
// World frame: x east, y north, z up (m), ground z = 0. Camera frame: x right, y down, z forward.
#ifndef KESTREL_TOOLS_SYNTH_FLIGHT_H_
#define KESTREL_TOOLS_SYNTH_FLIGHT_H_

#include <cstdint>
#include <string>
#include <vector>

#include "trainer/geometry/pose.h"

namespace kestrel::synth {

enum class PathType { kLanes, kCrossLanes, kOrbit, kWaypoints };
// "lanes", "cross-lanes", "orbit", "waypoints"; false for anything else.
bool ParsePathType(const std::string& name, PathType* type);
std::string PathTypeName(PathType type);

struct FlightOptions {
  double area_size = 160.0;  // side of the square flown over, centred on the origin (m)
  double altitude = 30.0;    // above ground (m); orbits fly 10 m higher
  double speed = 10.0;       // m/s
  double frame_rate = 2.0;   // frames per second
  double pitch_deg = 15.0;   // camera axis below the horizon
  int lanes = 4;             // survey lanes across the area, the outer ones on its edges: spacing area / (lanes - 1)
  int waypoints = 8;
  double look_ahead = 12.0;  // m: the heading aims at the path this far ahead
  double yaw_jitter_deg = 4.0;
  double pitch_jitter_deg = 2.0;
  double roll_jitter_deg = 3.0;
  bool bank = true;  // roll into turns: atan(v^2 curvature / g)
};

// How a test flight differs from the training flight of the same type.
struct FlightVariant {
  double lane_offset = 0.0;  // lanes shifted by this share of the spacing (those still over the area are flown)
  double altitude_offset = 0.0;
  double radius_scale = 1.0;  // orbit radius
  uint64_t seed = 0;          // waypoints, start of the orbit, jitter
};

struct FlightFrame {
  int64_t timestamp_us = 0;
  geometry::CameraPose pose;
};
using FlightSequence = std::vector<FlightFrame>;

// Frame i is at time i / frame_rate, i * speed / frame_rate metres along the path.
FlightSequence Fly(PathType type, const FlightOptions& options, const FlightVariant& variant);

// The camera-to-world rotation of a camera with heading `yaw` (radians counter-clockwise from
// east, seen from above), `pitch` below the horizon and `roll` (right side down positive):
// R_wc = Rz(yaw) R0 Rx(-pitch) Rz(roll), with R0 the camera looking east, level.
Eigen::Quaterniond CameraAttitude(double yaw, double pitch, double roll);

}  // namespace kestrel::synth

#endif  // KESTREL_TOOLS_SYNTH_FLIGHT_H_
