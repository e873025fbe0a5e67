#include "tools/synth/synth.h"

#include <algorithm>
#include <chrono>
#include <fstream>
#include <memory>
#include <optional>
#include <stdexcept>
#include <thread>

#include "tools/synth/frame_stream.h"
#include "tools/synth/random.h"
#include "tools/synth/scene.h"
#include "tools/synth/trajectory.h"
#include "trainer/util/progress.h"

namespace kestrel::synth {
namespace {

const char* PixelFormatName(PixelFormat format) {
  switch (format) {
    case PixelFormat::kRgb888:
      return "rgb888";
    case PixelFormat::kBgr888:
      return "bgr888";
    case PixelFormat::kGray8:
      return "gray8";
    case PixelFormat::kNv12:
    case PixelFormat::kNv21:
    case PixelFormat::kI420:
    case PixelFormat::kYuyv:
    case PixelFormat::kUyvy:
      return FormatName(format);  // not written by the stream writer
  }
  return "?";
}

void AddTrajectory(const std::filesystem::path& file, const std::vector<LabelledPose>& poses,
                   const TrajectoryPlacement& placement, double frame_rate, bool train,
                   std::vector<PlannedSequence>* plan) {
  std::vector<FlightSequence> flown = FlyTrajectory(poses, placement, frame_rate);
  std::vector<int> numbers;  // the real sequence numbers, in the order FlyTrajectory groups them
  for (size_t i = 0; i < poses.size(); ++i) {
    if (i == 0 || poses[i].sequence != poses[i - 1].sequence) numbers.push_back(poses[i].sequence);
  }
  for (size_t s = 0; s < flown.size(); ++s) {
    plan->push_back({train, file.string() + " seq" + std::to_string(numbers[s]), std::move(flown[s])});
  }
}

// Keeps at most max_frames of a split, the same share of each of its sequences.
void Truncate(std::vector<PlannedSequence>* plan, bool train, int max_frames) {
  if (max_frames <= 0) return;
  const auto sequences = std::count_if(plan->begin(), plan->end(), [&](const auto& p) { return p.train == train; });
  if (sequences == 0) return;
  const auto per_sequence = static_cast<size_t>((max_frames + sequences - 1) / sequences);
  int left = max_frames;
  for (PlannedSequence& p : *plan) {
    if (p.train != train) continue;
    p.frames.resize(std::min({p.frames.size(), per_sequence, static_cast<size_t>(std::max(left, 0))}));
    left -= static_cast<int>(p.frames.size());
  }
  plan->erase(std::remove_if(plan->begin(), plan->end(), [](const auto& p) { return p.frames.empty(); }), plan->end());
}

FlightOptions FlightOverCity(const SynthOptions& o) {
  FlightOptions flight = o.flight;
  flight.area_size = CitySide(o.city);
  return flight;
}

}  // namespace

std::vector<PlannedSequence> PlanFlights(const SynthOptions& o) {
  const FlightOptions flight = FlightOverCity(o);
  std::vector<PlannedSequence> plan;
  std::vector<LabelledPose> train_poses, test_poses, all_poses;
  if (!o.train_trajectory.empty()) train_poses = ReadCambridgeLabels(o.train_trajectory);
  if (!o.test_trajectory.empty()) test_poses = ReadCambridgeLabels(o.test_trajectory);
  all_poses = train_poses;
  all_poses.insert(all_poses.end(), test_poses.begin(), test_poses.end());
  std::optional<TrajectoryPlacement> placement;
  if (!all_poses.empty()) placement = PlaceTrajectory(all_poses, flight.area_size, flight.altitude);
  const Random seeds(o.seed);
  if (!train_poses.empty()) {
    AddTrajectory(o.train_trajectory, train_poses, *placement, flight.frame_rate, true, &plan);
  } else {
    for (size_t i = 0; i < o.train_paths.size(); ++i) {
      FlightVariant variant;
      variant.seed = seeds.Fork(100 + i).Bits();
      plan.push_back({true, PathTypeName(o.train_paths[i]), Fly(o.train_paths[i], flight, variant)});
    }
  }
  if (!test_poses.empty()) {
    AddTrajectory(o.test_trajectory, test_poses, *placement, flight.frame_rate, false, &plan);
  } else {
    for (size_t i = 0; i < o.test_paths.size(); ++i) {
      FlightVariant variant;
      variant.lane_offset = o.test_lane_offset;
      variant.altitude_offset = o.test_altitude_offset;
      variant.radius_scale = 0.8;
      variant.seed = seeds.Fork(200 + i).Bits();
      plan.push_back({false, PathTypeName(o.test_paths[i]) + " (test variant)", Fly(o.test_paths[i], flight, variant)});
    }
  }
  Truncate(&plan, true, o.max_frames);
  Truncate(&plan, false, o.max_frames);
  return plan;
}

SynthSummary RunSynth(const SynthOptions& o) {
  const auto start = std::chrono::steady_clock::now();
  if (o.out.empty()) throw std::invalid_argument("synth: no output directory");
  if (o.max_frames < 0) throw std::invalid_argument("synth: max frames " + std::to_string(o.max_frames) + " < 0");
  SynthSummary summary;
  summary.camera = PinholeCamera::Centred(o.width, o.height, o.focal);
  const FlightOptions flight = FlightOverCity(o);
  CheckExtraViewOptions(o.extra);
  std::vector<PlannedSequence> plan = PlanFlights(o);
  std::vector<Eigen::Vector3d> keep_out;
  for (size_t s = 0; s < plan.size(); ++s) {
    for (size_t i = 0; i < plan[s].frames.size(); ++i) {
      const Eigen::Vector3d& c = plan[s].frames[i].pose.position;
      if (!(c.z() > 0.1)) {
        throw std::invalid_argument("synth: sequence " + std::to_string(s + 1) + " (" + plan[s].source + ") frame " +
                                    std::to_string(i) + ": camera at height " + std::to_string(c.z()) +
                                    " m, not above the ground (raise --altitude)");
      }
      keep_out.push_back(c);
    }
  }
  const Scene scene = GenerateCity(o.seed, o.city, keep_out, &summary.city);
  std::vector<FlightSequence> flown;
  for (const PlannedSequence& p : plan) {
    if (p.train) flown.push_back(p.frames);
  }
  std::vector<FlightSequence> runs = PlanExtraViews(o.extra, flown, scene, o.city.keep_out_margin, o.seed);
  for (size_t r = 0; r < runs.size(); ++r) {
    plan.push_back({true, "extra views, run " + std::to_string(r + 1), std::move(runs[r]), true});
    summary.extra_frames += static_cast<int>(plan.back().frames.size());
  }
  summary.extra_sequences = static_cast<int>(runs.size());

  DatasetWriter writer(o.format, o.out, summary.camera);
  std::unique_ptr<FrameStreamWriter> stream;
  if (!o.stream.empty()) {
    stream = std::make_unique<FrameStreamWriter>(o.stream, summary.camera, o.stream_format, o.stream_row_alignment,
                                                 flight.frame_rate);
  }
  summary.threads =
      o.render.threads > 0 ? o.render.threads : std::max(1, static_cast<int>(std::thread::hardware_concurrency()));
  util::Progress progress("synth: rendering", static_cast<int64_t>(keep_out.size()) + summary.extra_frames, "frame");
  nlohmann::json sequences = nlohmann::json::array();
  int64_t done = 0;
  uint64_t stream_time_offset = 0;  // test sequences follow each other in the stream
  const auto frame_period_us = static_cast<uint64_t>(std::llround(1e6 / flight.frame_rate));
  for (const PlannedSequence& p : plan) {
    writer.BeginSequence(p.train);
    (p.train ? summary.train_sequences : summary.test_sequences)++;
    for (const FlightFrame& frame : p.frames) {
      const auto render_start = std::chrono::steady_clock::now();
      cv::Mat depth;
      const cv::Mat image = RenderWithDepth(scene, summary.camera, frame.pose, o.render, o.depth ? &depth : nullptr);
      const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - render_start).count();
      summary.render_seconds += seconds;
      if (p.extra) summary.extra_render_seconds += seconds;
      writer.AddFrame(image, frame.pose, o.depth ? &depth : nullptr);
      if (stream && !p.train) {
        stream->Add(image, stream_time_offset + static_cast<uint64_t>(frame.timestamp_us), &frame.pose);
      }
      (p.train ? summary.train_frames : summary.test_frames)++;
      progress.Update(++done, p.train ? "train" : "test");
    }
    if (!p.train && !p.frames.empty()) {
      stream_time_offset += static_cast<uint64_t>(p.frames.back().timestamp_us) + frame_period_us;
    }
    sequences.push_back({{"sequence", summary.train_sequences + summary.test_sequences},
                         {"split", p.train ? "train" : "test"},
                         {"source", p.source},
                         {"frames", p.frames.size()}});
  }
  writer.Finish();
  if (stream) {
    stream->Finish();
    summary.stream_frames = stream->frames();
    summary.stream_bytes = stream->bytes();
    summary.stream_stride_bytes = stream->stride_bytes();
  }
  progress.Finish();

  const PinholeCamera& c = summary.camera;
  const FlightOptions& f = flight;
  summary.description = {
      {"generator", "kestrel synth"},
      {"seed", o.seed},
      {"format", DatasetFormatName(o.format)},
      {"camera",
       {{"width", c.width},
        {"height", c.height},
        {"fx", c.fx},
        {"fy", c.fy},
        {"cx", c.cx},
        {"cy", c.cy},
        {"horizontal_fov_deg", c.HorizontalFovDeg()},
        {"vertical_fov_deg", c.VerticalFovDeg()}}},
      {"supersample", o.render.supersample},
      {"city",
       {{"side_m", CitySide(o.city)},
        {"block_pitch_m", o.city.block_pitch},
        {"road_width_m", o.city.road_width},
        {"sidewalk_width_m", o.city.sidewalk_width},
        {"keep_out_margin_m", o.city.keep_out_margin},
        {"shapes", summary.city.shapes},
        {"materials", summary.city.materials},
        {"buildings", summary.city.buildings},
        {"buildings_lowered", summary.city.lowered},
        {"shapes_dropped", summary.city.dropped}}},
      {"flight",
       {{"altitude_m", f.altitude},
        {"speed_mps", f.speed},
        {"frame_rate_hz", f.frame_rate},
        {"pitch_deg", f.pitch_deg},
        {"lanes", f.lanes},
        {"waypoints", f.waypoints},
        {"look_ahead_m", f.look_ahead},
        {"yaw_jitter_deg", f.yaw_jitter_deg},
        {"pitch_jitter_deg", f.pitch_jitter_deg},
        {"roll_jitter_deg", f.roll_jitter_deg},
        {"bank", f.bank},
        {"test_lane_offset", o.test_lane_offset},
        {"test_altitude_offset_m", o.test_altitude_offset}}},
      {"sequences", sequences},
      {"train_frames", summary.train_frames},
      {"test_frames", summary.test_frames},
      {"depth", o.depth},
      {"extra_views",
       {{"frames", summary.extra_frames},
        {"sequences", summary.extra_sequences},
        {"run_frames", o.extra.run},
        {"lateral_m", o.extra.lateral_m},
        {"along_m", o.extra.along_m},
        {"altitude_offset_m", {o.extra.altitude_min_m, o.extra.altitude_max_m}},
        {"pitch_deg", {o.extra.pitch_min_deg, o.extra.pitch_max_deg}},
        {"roll_deg", o.extra.roll_deg},
        {"yaw_deg", o.extra.yaw_deg}}},
  };
  if (stream) {
    summary.description["stream"] = {{"file", o.stream.filename().string()},
                                     {"frames", summary.stream_frames},
                                     {"pixel_format", PixelFormatName(o.stream_format)},
                                     {"stride_bytes", summary.stream_stride_bytes},
                                     {"bytes", summary.stream_bytes}};
  }
  const std::filesystem::path description = o.out / "synth.json";
  std::ofstream out(description, std::ios::binary);
  out << summary.description.dump(2) << "\n";
  out.close();
  if (!out) throw std::runtime_error(description.string() + ": cannot write");
  summary.dataset_bytes = writer.bytes_written() + static_cast<int64_t>(std::filesystem::file_size(description));
  summary.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return summary;
}

nlohmann::json SummaryJson(const SynthOptions& options, const SynthSummary& s) {
  nlohmann::json j = s.description;
  j["out"] = options.out.string();
  j["dataset_bytes"] = s.dataset_bytes;
  if (!options.stream.empty()) j["stream"]["path"] = options.stream.string();
  j["threads"] = s.threads;
  j["seconds"] = s.seconds;
  j["render_seconds"] = s.render_seconds;
  j["extra_render_seconds"] = s.extra_render_seconds;
  const int frames = s.train_frames + s.test_frames;
  j["frames_per_second"] = s.render_seconds > 0 ? frames / s.render_seconds : 0.0;
  return j;
}

}  // namespace kestrel::synth
