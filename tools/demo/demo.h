// `kestrel demo`: the whole product on data it makes itself, in one command.
//
//   1. synth     a synthetic town and flights (train and a different test flight), the test
//                flight also as a raw frame stream, and extra training views rendered around
//                the training flights (tools/synth/extra_views.h);
//   2. train     a small configuration with the paper's three changes: whole field of view,
//                rotation augmentation, LSTM head; the `cpu` preset's cosine schedule; the
//                validation split that picks best.pt is a share of the extra-view runs (with
//                no extra views: the preset's, the tail of each training flight);
//   3. export    best.pt to int8, calibrated on the training frames, with golden vectors;
//   4. compare   runtime vs integer reference (bit accuracy) and vs the float network on every
//                test frame;
//   5. fw-sim    kestrel-fw-sim plays the onboard computer over the test stream (latency,
//                deadlines, arena, heap, stack, errors against the true poses);
// then a summary table on stdout and in OUT/summary.md, with the plots beside it.
#ifndef KESTREL_TOOLS_DEMO_DEMO_H_
#define KESTREL_TOOLS_DEMO_DEMO_H_

#include <filesystem>
#include <string>

#include <nlohmann/json.hpp>

#include "tools/synth/extra_views.h"

namespace kestrel::demo {

// The demo's extra views (their count, ranges and run length; docs/demo.md has the measurements).
synth::ExtraViewOptions DefaultExtraViews();

struct DemoOptions {
  std::filesystem::path out = "demo-out";
  uint64_t seed = 1;
  int image_width = 192;  // rendered frames; 7-Scenes' field of view
  int image_height = 144;
  // The town and the test flight: the test flight re-flies the training lanes a few metres to
  // the side and higher (a route the vehicle has recorded once and flies again), in a town small
  // enough for a from-scratch network of a few minutes' training.
  double town_size_m = 80;
  double test_lane_offset = 0.1;  // share of the lane spacing
  double test_altitude_offset_m = 2;
  int input_size = 96;  // network input (whole view)
  double width_multiplier = 0.25;
  int sequence_length = 5;
  double augment_rotation_deg = 20;
  // Extra training views around the training flights, in runs of sequence_length frames (one
  // LSTM window each), drawn to cover the test flight's shift: across and along the flown
  // heading, above and below it, the attitude near the flights'. The last validation_share of
  // the runs are the validation split (never the test flight); 0 views: the flights' tails.
  synth::ExtraViewOptions extra = DefaultExtraViews();
  double validation_share = 0.1;
  // 8550 steps (57 an epoch with the extra views): 7 minutes in all on 2 idle cores
  // (docs/demo.md).
  int epochs = 150;
  int batch_windows = 4;                // windows per step: 20 frames
  double learning_rate = 2e-3;          // the preset's warm-up and cosine apply
  int threads = 0;                      // 0: every core
  std::filesystem::path fw_sim_binary;  // kestrel-fw-sim; empty: beside this executable
};

// Runs every step (progress on stderr) and returns the summary (also written to
// OUT/summary.json and OUT/summary.md). Throws std::runtime_error naming the failing step.
nlohmann::json RunDemo(const DemoOptions& options);

// The summary as the table the demo prints.
std::string SummaryTable(const nlohmann::json& summary);

}  // namespace kestrel::demo

#endif  // KESTREL_TOOLS_DEMO_DEMO_H_
