// `kestrel synth`: plans the training and test flights, generates the city around them,
// renders every frame and writes the dataset (and optionally the test flight as a raw frame
// stream for firmware-sim). Same options and seed, same bytes: the thread count changes only
// the speed.
#ifndef KESTREL_TOOLS_SYNTH_SYNTH_H_
#define KESTREL_TOOLS_SYNTH_SYNTH_H_

#include <cstdint>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "kestrel/preprocess.h"
#include "tools/synth/camera.h"
#include "tools/synth/city.h"
#include "tools/synth/dataset_writer.h"
#include "tools/synth/extra_views.h"
#include "tools/synth/flight.h"
#include "tools/synth/renderer.h"

namespace kestrel::synth {

struct SynthOptions {
  std::filesystem::path out;
  uint64_t seed = 1;
  DatasetFormat format = DatasetFormat::kCambridge;
  int width = 320;
  int height = 240;
  double focal = 0.0;  // pixels; 0: 7-Scenes' field of view (585 * width / 640)
  RenderOptions render;
  CityOptions city;
  FlightOptions flight;  // area_size is taken from the city
  // One sequence per entry; test flights are shifted (test_lane_offset, test_altitude_offset,
  // orbit radius 0.8, their own random draws).
  std::vector<PathType> train_paths = {PathType::kLanes, PathType::kCrossLanes};
  std::vector<PathType> test_paths = {PathType::kLanes};
  double test_lane_offset = 0.5;
  double test_altitude_offset = 5.0;
  // Cambridge label files flown instead of the path types (both placed by one transform).
  std::filesystem::path train_trajectory;
  std::filesystem::path test_trajectory;
  int max_frames = 0;  // per split, spread over its sequences (each truncated); 0: all
  // Extra training-only views around the training flights (after max_frames, which they do not
  // count against), written after the test sequences, one training sequence per run.
  ExtraViewOptions extra;
  bool depth = false;            // also write each frame's depth (DatasetWriter: X.depth.png)
  std::filesystem::path stream;  // empty: no frame stream
  PixelFormat stream_format = PixelFormat::kRgb888;
  int stream_row_alignment = 32;
};

struct PlannedSequence {
  bool train = true;
  std::string source;  // what is flown ("lanes", "<file> seq3", ...), for synth.json
  FlightSequence frames;
  bool extra = false;  // extra views (training only)
};

// The flights RunSynth renders, in order: the training sequences, then the test sequences
// (flight.area_size is the city's side). The extra views (PlanExtraViews) follow them, planned
// once the city is built.
std::vector<PlannedSequence> PlanFlights(const SynthOptions& options);

struct SynthSummary {
  PinholeCamera camera;
  int train_frames = 0;
  int test_frames = 0;
  int train_sequences = 0;  // the extra views' included
  int test_sequences = 0;
  int extra_frames = 0;  // of train_frames
  int extra_sequences = 0;
  CityStats city;
  int64_t dataset_bytes = 0;
  int stream_frames = 0;
  int64_t stream_bytes = 0;
  uint32_t stream_stride_bytes = 0;
  int threads = 1;
  double seconds = 0.0;               // everything
  double render_seconds = 0.0;        // rendering alone
  double extra_render_seconds = 0.0;  // of render_seconds, the extra views'
  nlohmann::json description;         // what synth.json holds
};

SynthSummary RunSynth(const SynthOptions& options);

// The summary `kestrel synth --json` prints (synth.json's description plus sizes and timings).
nlohmann::json SummaryJson(const SynthOptions& options, const SynthSummary& summary);

}  // namespace kestrel::synth

#endif  // KESTREL_TOOLS_SYNTH_SYNTH_H_
