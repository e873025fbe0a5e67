// kestrel demo: synth -> train -> export -> compare -> firmware-sim on data it makes itself.
#include <cstdio>
#include <memory>
#include <string>
#include <vector>

#include "tools/cli/commands.h"
#include "tools/demo/demo.h"
#include "trainer/util/output_paths.h"

namespace kestrel::tools {

void AddDemoCommand(CLI::App& app) {
  auto options = std::make_shared<demo::DemoOptions>();
  auto json_output = std::make_shared<bool>(false);
  auto extra_altitude = std::make_shared<std::vector<double>>(
      std::vector<double>{options->extra.altitude_min_m, options->extra.altitude_max_m});
  auto extra_pitch = std::make_shared<std::vector<double>>(
      std::vector<double>{options->extra.pitch_min_deg, options->extra.pitch_max_deg});
  CLI::App* cmd = app.add_subcommand(
      "demo",
      "The whole product on data it makes itself: render a synthetic town and flights, train a small network with "
      "whole view + rotation augmentation + LSTM head, export it to int8, check it bit for bit and against the float "
      "network, and run it on the simulated onboard computer; prints a summary table");
  cmd->add_option("--out", options->out, "Output folder (scene, run, model, plots, summary)")->capture_default_str();
  cmd->add_option("--seed", options->seed, "Seed of the town, the flights and the training")->capture_default_str();
  cmd->add_option("--image-width", options->image_width, "Rendered frame width")->capture_default_str();
  cmd->add_option("--image-height", options->image_height, "Rendered frame height")->capture_default_str();
  cmd->add_option("--town", options->town_size_m, "Side of the synthetic town (m)")->capture_default_str();
  cmd->add_option("--test-lane-offset", options->test_lane_offset,
                  "Test flight's sideways shift, as a share of the lane spacing")
      ->capture_default_str();
  cmd->add_option("--test-altitude-offset", options->test_altitude_offset_m, "Test flight's extra altitude (m)")
      ->capture_default_str();
  cmd->add_option("--extra-views", options->extra.views,
                  "Extra training views rendered around the training flights, in runs of --sequence-length frames; "
                  "the last --validation-share of the runs are the validation split (0: no extra views, the "
                  "flights' tails validate)")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  cmd->add_option("--extra-lateral", options->extra.lateral_m, "Extra views: offset across the heading, +-M (m)")
      ->capture_default_str();
  cmd->add_option("--extra-along", options->extra.along_m, "Extra views: offset along the heading, +-M (m)")
      ->capture_default_str();
  cmd->add_option("--extra-altitude", *extra_altitude, "Extra views: height offset MIN,MAX (m)")
      ->delimiter(',')
      ->expected(2)
      ->capture_default_str();
  cmd->add_option("--extra-pitch", *extra_pitch, "Extra views: camera pitch below the horizon MIN,MAX (deg)")
      ->delimiter(',')
      ->expected(2)
      ->capture_default_str();
  cmd->add_option("--extra-roll", options->extra.roll_deg, "Extra views: roll +-DEG")->capture_default_str();
  cmd->add_option("--extra-yaw", options->extra.yaw_deg, "Extra views: heading off the flown one +-DEG (180: any)")
      ->capture_default_str();
  cmd->add_option("--validation-share", options->validation_share,
                  "Share of the extra-view runs that are the validation split")
      ->capture_default_str();
  cmd->add_option("--input-size", options->input_size, "Network input side (whole view)")->capture_default_str();
  cmd->add_option("--width", options->width_multiplier, "GoogLeNet width multiplier")->capture_default_str();
  cmd->add_option("--sequence-length", options->sequence_length, "LSTM window (frames)")->capture_default_str();
  cmd->add_option("--epochs", options->epochs, "Training epochs")->capture_default_str();
  cmd->add_option("--batch", options->batch_windows, "Windows per training step")->capture_default_str();
  cmd->add_option("--lr", options->learning_rate, "Adam learning rate")->capture_default_str();
  cmd->add_option("--threads", options->threads, "Threads (0: every core)")->capture_default_str();
  cmd->add_option("--fw-sim", options->fw_sim_binary, "kestrel-fw-sim executable (default: beside kestrel)");
  cmd->add_flag("--json", *json_output, "Print the summary as JSON");
  cmd->callback([options, json_output, extra_altitude, extra_pitch] {
    options->extra.altitude_min_m = (*extra_altitude)[0];
    options->extra.altitude_max_m = (*extra_altitude)[1];
    options->extra.pitch_min_deg = (*extra_pitch)[0];
    options->extra.pitch_max_deg = (*extra_pitch)[1];
    util::RequireOwnOutputFolder({"--out", options->out}, "scene", "demo");  // or an earlier demo's
    const nlohmann::json summary = demo::RunDemo(*options);
    std::printf("%s", *json_output ? (summary.dump(2) + "\n").c_str() : ("\n" + demo::SummaryTable(summary)).c_str());
  });
}

}  // namespace kestrel::tools
