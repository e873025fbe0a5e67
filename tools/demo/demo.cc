#include "tools/demo/demo.h"

#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <sstream>
#include <stdexcept>

#include "tools/synth/synth.h"
#include "trainer/data/dataset.h"
#include "trainer/data/validation_split.h"
#include "trainer/eval/metrics.h"
#include "trainer/eval/plots.h"
#include "trainer/export/compare.h"
#include "trainer/export/exporter.h"
#include "trainer/train/presets.h"
#include "trainer/train/trainer.h"
#include "trainer/util/atomic_file.h"
#include "trainer/util/cores.h"

namespace kestrel::demo {
namespace {

using Clock = std::chrono::steady_clock;

double SecondsSince(Clock::time_point start) { return std::chrono::duration<double>(Clock::now() - start).count(); }

void Banner(int step, const char* what) { std::fprintf(stderr, "\n== demo %d/5: %s\n", step, what); }

std::filesystem::path DefaultFwSim() {
  char self[4096];
  const ssize_t n = readlink("/proc/self/exe", self, sizeof(self) - 1);
  if (n <= 0) throw std::runtime_error("demo: cannot find this executable's directory; pass --fw-sim");
  self[n] = '\0';
  return std::filesystem::path(self).parent_path() / "kestrel-fw-sim";
}

// Runs kestrel-fw-sim over the stream and returns its JSON report.
nlohmann::json RunFwSim(const std::filesystem::path& binary, const std::filesystem::path& model,
                        const std::filesystem::path& stream, const std::filesystem::path& report) {
  if (!std::filesystem::exists(binary)) {
    throw std::runtime_error("demo: " + binary.string() + " does not exist (build the kestrel-fw-sim target)");
  }
  const std::string command = "'" + binary.string() + "' --model '" + model.string() + "' --stream '" +
                              stream.string() + "' --json --quiet > '" + report.string() + "'";
  const int status = std::system(command.c_str());
  if (status != 0) throw std::runtime_error("demo: kestrel-fw-sim failed (exit status " + std::to_string(status) + ")");
  std::ifstream in(report);
  return nlohmann::json::parse(in);
}

// The names of the last `count` training sequences of a Cambridge-layout synth output (the last
// extra-view runs): synth numbers its sequences seq1, seq2, ... in the order it writes them.
std::vector<std::string> LastSequences(const synth::SynthSummary& s, int count) {
  std::vector<std::string> names;
  const int last = s.train_sequences + s.test_sequences;
  for (int n = last - count + 1; n <= last; ++n) names.push_back("seq" + std::to_string(n));
  return names;
}

nlohmann::json Figures(const eval::ErrorSummary& e) {
  return {{"median_position_m", e.median_position_m}, {"median_orientation_deg", e.median_orientation_deg}};
}

// Root mean squares per axis (metres; degrees), from the variances the model stores.
nlohmann::json StandardDeviations(const PoseVariances& v) {
  nlohmann::json position = nlohmann::json::array(), orientation = nlohmann::json::array();
  for (int axis = 0; axis < 3; ++axis) {
    position.push_back(std::sqrt(v.position[axis]));
    orientation.push_back(std::sqrt(v.orientation[axis]) * 180.0 / M_PI);
  }
  return {{"frames", v.held_out_frames}, {"position_sd_m", position}, {"orientation_sd_deg", orientation}};
}

}  // namespace

synth::ExtraViewOptions DefaultExtraViews() {
  synth::ExtraViewOptions extra;
  extra.views = 400;
  extra.lateral_m = 4.0;
  extra.along_m = 2.5;
  extra.altitude_min_m = -1.0;
  extra.altitude_max_m = 4.0;
  extra.pitch_min_deg = 11.0;
  extra.pitch_max_deg = 19.0;
  extra.roll_deg = 6.0;
  extra.yaw_deg = 10.0;
  return extra;
}

namespace {

// The preset for this kind of machine (schedule, validation split, best.pt), then the demo's own
// settings; the validation recordings are the scene's to say.
train::TrainConfig DemoTrainConfig(const DemoOptions& options, const std::filesystem::path& scene) {
  train::TrainConfig config = train::ApplyJson(train::TrainConfig{}, train::PresetSettings("cpu"), "preset 'cpu'");
  config.data = scene.string();
  config.input.width = config.input.height = options.input_size;
  config.augment_rotation_deg = options.augment_rotation_deg;
  config.width_multiplier = options.width_multiplier;
  config.head = model::HeadKind::kLstm;
  config.sequence_length = options.sequence_length;
  config.sequence_stride = options.sequence_length;  // every frame once per epoch (and once rotated)
  config.epochs = options.epochs;
  config.batch_size = options.batch_windows;
  config.learning_rate = options.learning_rate;
  config.seed = options.seed;
  config.threads = options.threads;
  config.eval_every_epochs = 1;
  return config;
}

}  // namespace

nlohmann::json RunDemo(const DemoOptions& options) {
  const Clock::time_point start = Clock::now();
  const std::filesystem::path scene = options.out / "scene";
  // Every setting checked before the town is rendered (minutes) or a folder is made: the
  // training configuration and its network's size, the thread count the renderer uses too.
  util::CheckedThreadCount("--threads", options.threads);
  train::Validate(DemoTrainConfig(options, scene));
  if (options.extra.views > 0 && !(options.validation_share > 0.0 && options.validation_share < 1.0)) {
    throw std::invalid_argument("demo: --validation-share must lie in (0, 1)");
  }
  std::filesystem::create_directories(options.out);
  const std::filesystem::path stream = scene / "test.kstream";
  const std::filesystem::path run = options.out / "run";
  const std::filesystem::path model = options.out / "model.kestrel";
  nlohmann::json summary;
  summary["seed"] = options.seed;

  Banner(1, "synthetic town and flights (kestrel synth)");
  Clock::time_point t = Clock::now();
  synth::SynthOptions synth_options;
  synth_options.out = scene;
  synth_options.seed = options.seed;
  synth_options.width = options.image_width;
  synth_options.height = options.image_height;
  synth_options.stream = stream;
  synth_options.city.size = static_cast<float>(options.town_size_m);
  synth_options.test_lane_offset = options.test_lane_offset;
  synth_options.test_altitude_offset = options.test_altitude_offset_m;
  synth_options.render.threads = options.threads;
  synth_options.extra = options.extra;
  synth_options.extra.run = options.sequence_length;
  const synth::SynthSummary scene_summary = synth::RunSynth(synth_options);
  summary["synth"] = {{"train_frames", scene_summary.train_frames},
                      {"test_frames", scene_summary.test_frames},
                      {"extra_frames", scene_summary.extra_frames},
                      {"extra_sequences", scene_summary.extra_sequences},
                      {"extra_render_seconds", scene_summary.extra_render_seconds},
                      {"town_m", synth::CitySide(synth_options.city)},
                      {"image", std::to_string(options.image_width) + "x" + std::to_string(options.image_height)},
                      {"seconds", SecondsSince(t)}};

  Banner(2, "training: whole view + rotation augmentation + LSTM head (kestrel train)");
  t = Clock::now();
  train::TrainConfig config = DemoTrainConfig(options, scene);
  if (scene_summary.extra_sequences > 0) {
    // Validation: the last runs of extra views, frames like the training views around the
    // flights; the flights themselves are trained on whole.
    config.val_fraction = 0;
    config.val_recordings = LastSequences(
        scene_summary,
        std::max(1, static_cast<int>(std::lround(options.validation_share * scene_summary.extra_sequences))));
  }
  std::filesystem::remove_all(run);  // a fresh run each time: the demo shows training from scratch
  const train::TrainResult trained = train::Train(config, run);
  if (trained.outcome == train::TrainResult::Outcome::kNonFiniteLoss) {
    throw std::runtime_error("demo: training stopped: " + trained.message);
  }
  summary["train"] = {{"epochs", trained.epochs_done},
                      {"steps", trained.global_step},
                      {"best_epoch", trained.best ? trained.best->epoch : trained.epochs_done},
                      {"images_per_second", trained.images_per_second},
                      {"data_wait_share", trained.data_wait_share},
                      {"config", train::ToJson(config)},
                      {"seconds", SecondsSince(t)}};

  Banner(3, "int8 export with golden vectors (kestrel export)");
  t = Clock::now();
  exporter::ExportOptions export_options;
  export_options.threads = options.threads;
  const exporter::ExportReport exported = exporter::ExportRun(run, scene, export_options, model);
  summary["export"] = {{"model", model.string()},
                       {"model_bytes", exported.model_bytes},
                       {"calibration_frames", exported.calibration_frames},
                       {"golden_frames", exported.golden_frames},
                       {"seconds", SecondsSince(t)}};

  Banner(4, "bit accuracy and float parity on the test flight (kestrel compare)");
  t = Clock::now();
  exporter::CompareOptions compare_options;
  compare_options.model_file = model;
  compare_options.data = scene;
  compare_options.checkpoint = run;
  compare_options.threads = options.threads;
  const exporter::CompareReport compared = exporter::Compare(compare_options);
  nlohmann::json compare_json = exporter::ToJson(compared);
  compare_json.erase("layers");
  compare_json.erase("int_poses");  // per frame; the summary keeps the figures
  compare_json["layers"] = compared.layers.size();
  compare_json["seconds"] = SecondsSince(t);
  summary["compare"] = compare_json;
  // The covariance the model carries (fitted by the exporter on the first test frames, as kestrel
  // export does) beside the same root mean squares over every test frame.
  if (exported.covariance.known) {
    summary["covariance"] = {
        {"stored", StandardDeviations(exported.covariance)},
        {"int8_test_errors", StandardDeviations(exporter::PoseErrorVariances(compared.int_poses, compared.truth))}};
  }
  // What needs no learning, on the same test frames: the network must beat both. They get the
  // frames the network trained on (extra views included, the validation split not).
  const data::TrainValidationSplit split =
      train::SplitValidation(config, data::LoadDataset(scene, data::Split::kTrain));
  const data::Dataset& train_set = split.train;
  const data::Dataset test_set = data::LoadDataset(scene, data::Split::kTest);
  summary["baselines"] = eval::ToJson(eval::ComputeBaselines(train_set, test_set));
  summary["baselines"]["training_frames"] = train_set.frames.size();
  // The same comparison on the validation split: what the demo's settings were chosen on.
  if (!split.validation.frames.empty() && trained.best) {
    const eval::ErrorSummary thumbnail = eval::Summarize(eval::ComputeFrameErrors(
        eval::Poses(split.validation), eval::NearestThumbnailBaseline(train_set, split.validation)));
    summary["validation"] = {{"frames", split.validation.frames.size()},
                             {"float_best",
                              {{"median_position_m", trained.best->val_position_m},
                               {"median_orientation_deg", trained.best->val_orientation_deg}}},
                             {"nearest_thumbnail", Figures(thumbnail)}};
  }
  eval::PlotTrajectory(eval::Poses(train_set), compared.truth, compared.int_poses, options.out / "trajectory_int8.png",
                       "test flight: int8 runtime vs ground truth (top view)");

  Banner(5, "onboard computer over the test stream (kestrel-fw-sim)");
  t = Clock::now();
  const std::filesystem::path fw_sim = options.fw_sim_binary.empty() ? DefaultFwSim() : options.fw_sim_binary;
  nlohmann::json onboard = RunFwSim(fw_sim, model, stream, options.out / "fw_sim.json");
  onboard["seconds"] = SecondsSince(t);
  summary["fw_sim"] = onboard;

  summary["plots"] = {(run / "error_curves.png").string(), (run / "trajectory.png").string(),
                      (options.out / "trajectory_int8.png").string()};
  summary["total_seconds"] = SecondsSince(start);
  util::WriteFileAtomically(options.out / "summary.json", summary.dump(2) + "\n");
  util::WriteFileAtomically(options.out / "summary.md", "# Kestrel demo\n\n```\n" + SummaryTable(summary) + "```\n");
  return summary;
}

std::string SummaryTable(const nlohmann::json& s) {
  const nlohmann::json& c = s.at("compare");
  const nlohmann::json& f = s.at("fw_sim");
  auto number = [](const nlohmann::json& j, const char* key) {
    return j.contains(key) ? j.at(key).get<double>() : 0.0;
  };
  std::ostringstream out;
  char line[256];
  std::snprintf(line, sizeof(line), "Kestrel demo, seed %llu: synthetic %.0f m town, %d train / %d test frames at %s\n",
                static_cast<unsigned long long>(s.at("seed").get<uint64_t>()), number(s.at("synth"), "town_m"),
                s.at("synth").at("train_frames").get<int>(), s.at("synth").at("test_frames").get<int>(),
                s.at("synth").at("image").get<std::string>().c_str());
  out << line;
  if (s.at("synth").value("extra_frames", 0) > 0) {
    std::snprintf(line, sizeof(line), "  of the train frames %d extra views (%d runs), %.1f ms each to render\n",
                  s.at("synth").at("extra_frames").get<int>(), s.at("synth").at("extra_sequences").get<int>(),
                  1e3 * number(s.at("synth"), "extra_render_seconds") / s.at("synth").at("extra_frames").get<int>());
    out << line;
  }
  out << "                        median position   median orientation\n";
  std::snprintf(line, sizeof(line), "  float (libtorch)      %10.3f m       %10.2f deg\n",
                number(c, "float_median_position_m"), number(c, "float_median_orientation_deg"));
  out << line;
  std::snprintf(line, sizeof(line), "  int8 runtime          %10.3f m       %10.2f deg\n",
                number(c, "int_median_position_m"), number(c, "int_median_orientation_deg"));
  out << line;
  for (const auto& [kind, baseline] : {std::pair{"baseline:", "mean_pose"}, std::pair{"baseline:", "nearest_thumbnail"},
                                       std::pair{"bound:", "nearest_pose_bound"}}) {
    const nlohmann::json& b = s.at("baselines").at(baseline);
    std::snprintf(line, sizeof(line), "  %-9s %-18s %6.3f m       %10.2f deg\n", kind, baseline,
                  number(b, "median_position_m"), number(b, "median_orientation_deg"));
    out << line;
  }
  if (s.contains("validation")) {
    const nlohmann::json& v = s.at("validation");
    std::snprintf(line, sizeof(line),
                  "  validation (%d frames): float best.pt %.3f m / %.2f deg, nearest thumbnail %.3f m / %.2f deg\n",
                  v.at("frames").get<int>(), number(v.at("float_best"), "median_position_m"),
                  number(v.at("float_best"), "median_orientation_deg"),
                  number(v.at("nearest_thumbnail"), "median_position_m"),
                  number(v.at("nearest_thumbnail"), "median_orientation_deg"));
    out << line;
  }
  std::snprintf(line, sizeof(line), "  int8 / float          %10.3f x       %10.3f x\n",
                number(c, "int_over_float_position"), number(c, "int_over_float_orientation"));
  out << line;
  if (s.contains("covariance")) {
    for (const char* which : {"stored", "int8_test_errors"}) {
      const nlohmann::json& v = s.at("covariance").at(which);
      const nlohmann::json& p = v.at("position_sd_m");
      const nlohmann::json& o = v.at("orientation_sd_deg");
      std::snprintf(line, sizeof(line), "  %-21s x y z %.2f %.2f %.2f m, about the camera's x y z %.2f %.2f %.2f deg\n",
                    std::string(which) == "stored" ? "covariance in model" : "int8 RMS error", p[0].get<double>(),
                    p[1].get<double>(), p[2].get<double>(), o[0].get<double>(), o[1].get<double>(), o[2].get<double>());
      out << line;
    }
    std::snprintf(line, sizeof(line), "    (the model's from its first %d test frames, the RMS over all %d)\n",
                  s.at("covariance").at("stored").at("frames").get<int>(), c.at("frames").get<int>());
    out << line;
  }
  std::snprintf(line, sizeof(line),
                "bit accuracy: %lld values in %lld layers over %d frames, %lld differ from the integer reference\n",
                c.at("compared_values").get<long long>(), c.at("layers").get<long long>(), c.at("frames").get<int>(),
                c.at("mismatched_values").get<long long>());
  out << line;
  std::snprintf(
      line, sizeof(line), "onboard (kestrel-fw-sim, %d frames): latency p50 %.2f ms, p99 %.2f ms, %d deadline misses\n",
      f.value("frames", 0), number(f, "latency_ms_p50"), number(f, "latency_ms_p99"), f.value("deadline_misses", 0));
  out << line;
  std::snprintf(line, sizeof(line), "  arena %lld bytes, stack %lld bytes, heap allocations %lld\n",
                f.value("arena_bytes", 0LL), f.value("stack_bytes", 0LL), f.value("heap_allocations", 0LL));
  out << line;
  if (f.contains("position_error_m_median")) {
    std::snprintf(line, sizeof(line), "  onboard errors: median %.3f m, %.2f deg\n",
                  number(f, "position_error_m_median"), number(f, "orientation_error_deg_median"));
    out << line;
  }
  const nlohmann::json& t = s.at("train");
  std::snprintf(line, sizeof(line), "training: %lld epochs, %lld steps; exported best.pt, epoch %lld (validation)\n",
                t.at("epochs").get<long long>(), t.at("steps").get<long long>(),
                t.value("best_epoch", t.at("epochs").get<long long>()));
  out << line;
  out << "plots:";
  for (const auto& plot : s.at("plots")) out << " " << plot.get<std::string>();
  out << "\n";
  std::snprintf(line, sizeof(line),
                "wall time: synth %.0f s, train %.0f s, export %.0f s, compare %.0f s, fw-sim %.0f s; total %.0f s\n",
                number(s.at("synth"), "seconds"), number(s.at("train"), "seconds"), number(s.at("export"), "seconds"),
                number(c, "seconds"), number(f, "seconds"), number(s, "total_seconds"));
  out << line;
  return out.str();
}

}  // namespace kestrel::demo
