// Extra training views: frames at random poses around the training flights, that no flight
// took, for the training split only (issue 17: a pose regressor interpolates between its
// training poses, so views beside and above the flown corridor teach it where a shifted test
// flight is).
//
// The views come in runs of `run` frames: a run re-flies `run` consecutive frames of a training
// flight (chosen uniformly among all the places such a run fits) shifted by one horizontal
// offset (across the frame's heading in [-lateral, lateral], along it in [-along, along]) and
// one height offset (in [altitude_min, altitude_max]), with one attitude for the whole run:
// heading = the flown frame's heading + a yaw in [-yaw, yaw] (180: any), pitch below the horizon
// in [pitch_min, pitch_max], roll in [-roll, roll] (CameraAttitude's angles). A run is a short
// coherent flight, so an LSTM's windows of `run` frames stay meaningful; each run is written
// as a training sequence of its own. A draw whose camera comes within the city's keep-out
// margin of a shape's bounding box, or below 1 m, is drawn again (the city is not changed for
// the extra views: the same seed gives the same town with or without them).
#ifndef KESTREL_TOOLS_SYNTH_EXTRA_VIEWS_H_
#define KESTREL_TOOLS_SYNTH_EXTRA_VIEWS_H_

#include <cstdint>
#include <vector>

#include "tools/synth/flight.h"
#include "tools/synth/scene.h"

namespace kestrel::synth {

struct ExtraViewOptions {
  int views = 0;  // frames in all; a last run may be shorter
  int run = 1;    // frames per run (one training sequence each)
  double lateral_m = 3.0;
  double along_m = 2.5;
  double altitude_min_m = -2.0;
  double altitude_max_m = 4.0;
  double pitch_min_deg = 8.0;
  double pitch_max_deg = 25.0;
  double roll_deg = 8.0;
  double yaw_deg = 180.0;
};

// Throws std::invalid_argument for an empty or inverted range or a negative count.
void CheckExtraViewOptions(const ExtraViewOptions& options);

// The runs, deterministic from `seed`, around the training flights `training` (frames with
// their poses and timestamps). Throws when views > 0 and no training frame is given, or when
// no free pose is found around the flights after many draws.
std::vector<FlightSequence> PlanExtraViews(const ExtraViewOptions& options, const std::vector<FlightSequence>& training,
                                           const Scene& scene, float keep_out_margin, uint64_t seed);

}  // namespace kestrel::synth

#endif  // KESTREL_TOOLS_SYNTH_EXTRA_VIEWS_H_
