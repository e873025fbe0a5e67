// `kestrel synth`: a synthetic scene and flights over it, rendered into a dataset in the
// Cambridge or 7-Scenes layout (and optionally a raw frame stream for firmware-sim).
#include <cstdio>
#include <memory>
#include <string>
#include <vector>

#include "tools/cli/commands.h"
#include "tools/synth/synth.h"
#include "trainer/util/cores.h"
#include "trainer/util/output_paths.h"

namespace kestrel::tools {
namespace {

struct SynthArguments {
  synth::SynthOptions options;
  std::string format = "cambridge";
  std::vector<std::string> train_paths = {"lanes", "cross-lanes"};
  std::vector<std::string> test_paths = {"lanes"};
  std::string stream_format = "rgb";
  bool no_bank = false;
  bool json = false;
  std::vector<double> extra_altitude = {-2.0, 4.0};
  std::vector<double> extra_pitch = {8.0, 25.0};
};

std::vector<synth::PathType> PathTypes(const std::vector<std::string>& names) {
  std::vector<synth::PathType> types;
  for (const std::string& name : names) {
    synth::PathType type;
    if (!synth::ParsePathType(name, &type)) throw CLI::ValidationError("path type", "unknown path type '" + name + "'");
    types.push_back(type);
  }
  return types;
}

void Run(SynthArguments& a) {
  synth::SynthOptions& o = a.options;
  util::CheckedThreadCount("--threads", o.render.threads);  // 1000 render threads on 2 cores stall the machine
  util::RequireOwnOutputFolder({"--out", o.out}, "synth.json", "synthetic dataset");
  synth::ParseDatasetFormat(a.format, &o.format);
  o.train_paths = PathTypes(a.train_paths);
  o.test_paths = PathTypes(a.test_paths);
  o.flight.bank = !a.no_bank;
  o.extra.altitude_min_m = a.extra_altitude[0];
  o.extra.altitude_max_m = a.extra_altitude[1];
  o.extra.pitch_min_deg = a.extra_pitch[0];
  o.extra.pitch_max_deg = a.extra_pitch[1];
  o.stream_format = a.stream_format == "bgr"    ? PixelFormat::kBgr888
                    : a.stream_format == "gray" ? PixelFormat::kGray8
                                                : PixelFormat::kRgb888;
  const synth::SynthSummary s = synth::RunSynth(o);
  if (a.json) {
    std::printf("%s\n", synth::SummaryJson(o, s).dump(2).c_str());
    return;
  }
  const int frames = s.train_frames + s.test_frames;
  std::printf(
      "synth: %d train + %d test frames (%dx%d, %s layout) in %s: %.1f MB, %.1f s (%.1f frames/s on %d threads)\n",
      s.train_frames, s.test_frames, s.camera.width, s.camera.height, a.format.c_str(), o.out.string().c_str(),
      s.dataset_bytes / 1e6, s.seconds, s.render_seconds > 0 ? frames / s.render_seconds : 0.0, s.threads);
  if (s.extra_frames > 0) {
    std::printf("synth: %d extra training views in %d sequences (of the train frames), %.1f ms each to render\n",
                s.extra_frames, s.extra_sequences, 1e3 * s.extra_render_seconds / s.extra_frames);
  }
  if (!o.stream.empty()) {
    std::printf("synth: frame stream %s: %d test frames, %.1f MB\n", o.stream.string().c_str(), s.stream_frames,
                s.stream_bytes / 1e6);
  }
}

}  // namespace

void AddSynthCommand(CLI::App& app) {
  auto args = std::make_shared<SynthArguments>();
  synth::SynthOptions& o = args->options;
  CLI::App* cmd = app.add_subcommand(
      "synth",
      "Generate a synthetic scene (a textured city with a skyline) and render training and test flights over it "
      "into a dataset in the Cambridge Landmarks or 7-Scenes layout, with exact poses. Same options and seed, same "
      "bytes (the thread count only changes the speed). Writes synth.json (what was generated) and "
      "camera-intrinsics.txt beside the frames. See docs/synth.md.");
  cmd->add_option(
         "--out", o.out,
         "Output directory: a new or empty folder, or an earlier synth's (it holds synth.json; created if needed)")
      ->required();
  cmd->add_option("--seed", o.seed, "Seed of the scene, flights and textures")->capture_default_str();
  cmd->add_option("--format", args->format, "Dataset layout")
      ->check(CLI::IsMember({"cambridge", "7scenes"}))
      ->capture_default_str();
  auto* camera = "Camera";
  cmd->add_option("--width", o.width, "Image width (pixels)")
      ->group(camera)
      ->check(CLI::Range(2, 8192))
      ->capture_default_str();
  cmd->add_option("--height", o.height, "Image height (pixels)")
      ->group(camera)
      ->check(CLI::Range(2, 8192))
      ->capture_default_str();
  cmd->add_option("--focal", o.focal,
                  "Focal length fx = fy (pixels); 0 keeps 7-Scenes' field of view: 585 * width / 640 (57.4 deg across)")
      ->group(camera)
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  cmd->add_option("--supersample", o.render.supersample, "Rays per pixel along each axis (n x n per pixel)")
      ->group(camera)
      ->check(CLI::Range(1, 16))
      ->capture_default_str();
  cmd->add_option(
         "--threads", o.render.threads,
         "Render threads, at most the cores this process may use; 0: all of them (the output does not depend on it)")
      ->group(camera)
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  auto* scene = "Scene";
  cmd->add_option("--city-size", o.city.size, "Side of the square city (m), rounded to whole blocks; flights cover it")
      ->group(scene)
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  cmd->add_option("--block-pitch", o.city.block_pitch, "City block pitch, road centre to road centre (m)")
      ->group(scene)
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  cmd->add_option("--keep-out", o.city.keep_out_margin,
                  "Clearance between the flights and any shape (m): buildings below a flight are lowered")
      ->group(scene)
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  auto* flight = "Flights";
  cmd->add_option("--train-path", args->train_paths,
                  "Training flights, one sequence each (comma list of lanes, cross-lanes, orbit, waypoints)")
      ->group(flight)
      ->delimiter(',')
      ->check(CLI::IsMember({"lanes", "cross-lanes", "orbit", "waypoints"}))
      ->capture_default_str();
  cmd->add_option("--test-path", args->test_paths,
                  "Test flights (same choices), flown shifted: lanes offset by --test-lane-offset spacings, "
                  "--test-altitude-offset higher, orbits at 0.8 of the radius, other waypoints")
      ->group(flight)
      ->delimiter(',')
      ->check(CLI::IsMember({"lanes", "cross-lanes", "orbit", "waypoints"}))
      ->capture_default_str();
  cmd->add_option("--train-trajectory", o.train_trajectory,
                  "A Cambridge label file (dataset_train.txt) flown instead of --train-path: each of its sequences "
                  "becomes one, placed over the city (levelled, centred, scaled down to fit, lowest camera at "
                  "--altitude; docs/synth.md)")
      ->group(flight)
      ->check(CLI::ExistingFile);
  cmd->add_option(
         "--test-trajectory", o.test_trajectory,
         "A Cambridge label file flown instead of --test-path (placed with the training file by one transform)")
      ->group(flight)
      ->check(CLI::ExistingFile);
  cmd->add_option("--altitude", o.flight.altitude, "Flight altitude above ground (m); orbits fly 10 m higher")
      ->group(flight)
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  cmd->add_option("--speed", o.flight.speed, "Ground speed (m/s)")
      ->group(flight)
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  cmd->add_option("--fps", o.flight.frame_rate, "Frames per second along the flights (and of the stream)")
      ->group(flight)
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  cmd->add_option("--pitch", o.flight.pitch_deg, "Camera (gimbal) angle below the horizon (deg)")
      ->group(flight)
      ->check(CLI::Range(-90.0, 90.0))
      ->capture_default_str();
  cmd->add_option("--lanes", o.flight.lanes,
                  "Survey lanes of a lanes / cross-lanes flight, the outer two on the city's edges (test flights fly "
                  "the ones between)")
      ->group(flight)
      ->check(CLI::Range(2, 1000))
      ->capture_default_str();
  cmd->add_option("--waypoints", o.flight.waypoints, "Random waypoints of a waypoints flight")
      ->group(flight)
      ->check(CLI::Range(2, 1000))
      ->capture_default_str();
  cmd->add_option("--look-ahead", o.flight.look_ahead, "The heading aims at the path this far ahead (m)")
      ->group(flight)
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  cmd->add_option("--yaw-jitter", o.flight.yaw_jitter_deg, "Amplitude of the slow random yaw motion (deg)")
      ->group(flight)
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  cmd->add_option("--pitch-jitter", o.flight.pitch_jitter_deg, "Amplitude of the slow random pitch motion (deg)")
      ->group(flight)
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  cmd->add_option("--roll-jitter", o.flight.roll_jitter_deg, "Amplitude of the slow random roll motion (deg)")
      ->group(flight)
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  cmd->add_flag("--no-bank", args->no_bank, "Keep the camera level in turns (no roll into the turn)")->group(flight);
  cmd->add_option("--test-lane-offset", o.test_lane_offset, "Test lanes' shift, in lane spacings")
      ->group(flight)
      ->capture_default_str();
  cmd->add_option("--test-altitude-offset", o.test_altitude_offset, "Test flights fly this much higher (m)")
      ->group(flight)
      ->capture_default_str();
  cmd->add_option("--max-frames", o.max_frames,
                  "At most this many frames per split, the same number from each sequence (its first ones); 0: all")
      ->group(flight)
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  auto* extra = "Extra training views";
  cmd->add_option("--extra-views", o.extra.views,
                  "Training-only frames at random poses around the training flights (docs/synth.md): runs re-flying "
                  "stretches of a training flight shifted and re-aimed, one training sequence per run, written after "
                  "the test sequences; not counted by --max-frames")
      ->group(extra)
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  cmd->add_option("--extra-run", o.extra.run, "Frames per run (one pose offset and attitude per run)")
      ->group(extra)
      ->check(CLI::Range(1, 100000))
      ->capture_default_str();
  cmd->add_option("--extra-lateral", o.extra.lateral_m,
                  "Horizontal offset across the flown heading, uniform in [-M, M] (m)")
      ->group(extra)
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  cmd->add_option("--extra-along", o.extra.along_m, "Horizontal offset along the flown heading, uniform in [-M, M] (m)")
      ->group(extra)
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  cmd->add_option("--extra-altitude", args->extra_altitude,
                  "MIN,MAX: height offset from the flown frame, uniform (m; negative is lower)")
      ->group(extra)
      ->delimiter(',')
      ->expected(2)
      ->capture_default_str();
  cmd->add_option("--extra-pitch", args->extra_pitch, "MIN,MAX: camera axis below the horizon, uniform (deg)")
      ->group(extra)
      ->delimiter(',')
      ->expected(2)
      ->capture_default_str();
  cmd->add_option("--extra-roll", o.extra.roll_deg, "Roll, uniform in [-DEG, DEG]")
      ->group(extra)
      ->check(CLI::Range(0.0, 180.0))
      ->capture_default_str();
  cmd->add_option("--extra-yaw", o.extra.yaw_deg,
                  "Heading: the flown frame's plus a yaw uniform in [-DEG, DEG]; 180: any heading")
      ->group(extra)
      ->check(CLI::Range(0.0, 180.0))
      ->capture_default_str();
  cmd->add_flag("--depth", o.depth,
                "Also write each frame's depth beside its image: X.color.png / X.png -> X.depth.png, 16-bit "
                "millimetres of z-depth, 0 = none (sky, or beyond 65.535 m)")
      ->group(camera);
  auto* stream = "Frame stream";
  cmd->add_option("--stream", o.stream,
                  "Also write the test flight as a raw frame stream for firmware-sim (docs/frame-stream.md)")
      ->group(stream);
  cmd->add_option("--stream-format", args->stream_format, "Pixel format of the stream")
      ->group(stream)
      ->check(CLI::IsMember({"rgb", "bgr", "gray"}))
      ->capture_default_str();
  cmd->add_option("--stream-row-align", o.stream_row_alignment,
                  "Stream rows are padded to a multiple of this many bytes (1: no padding)")
      ->group(stream)
      ->check(CLI::Range(1, 4096))
      ->capture_default_str();
  cmd->add_flag("--json", args->json, "Print a JSON summary (frames, sizes, time) on stdout");
  cmd->callback([args] { Run(*args); });
}

}  // namespace kestrel::tools
