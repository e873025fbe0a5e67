// `kestrel import colmap` and `kestrel import video`: a dataset of your own flight, from a COLMAP
// reconstruction or from a video with a pose log, in Kestrel's pose-list format
// (docs/datasets.md, "From your own flight").
#include <cstdio>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "tools/cli/commands.h"
#include "trainer/import/colmap_import.h"
#include "trainer/import/video_import.h"
#include "trainer/util/output_paths.h"

namespace kestrel::tools {
namespace {

struct SplitFlags {
  import::SplitOptions split;
  bool skip_bad = false;
  bool json = false;

  void AddTo(CLI::App* command, bool folders) {
    command
        ->add_option("--test-every", split.test_every,
                     "Test split: frames 0, N, 2N, ... in dataset order (folder, then the number in the file name); "
                     "0: no test split")
        ->check(CLI::NonNegativeNumber)
        ->capture_default_str();
    if (folders) {
      command
          ->add_option("--test-folders", split.test_folders,
                       "Test split: the images in these folders of --images (comma list, e.g. seq-02)")
          ->delimiter(',')
          ->excludes("--test-every");
    }
    command->add_flag("--skip-bad", skip_bad,
                      "Leave out bad rows (each named by file and line, with a count per reason) instead of failing");
    command->add_flag("--json", json, "Print the summary as JSON");
  }
};

nlohmann::json WrittenJson(const import::WrittenDataset& w, const import::BadRows& bad) {
  std::vector<std::string> files, skipped;
  for (const auto& file : w.files) files.push_back(file.string());
  for (const data::BadItem& item : bad.items()) skipped.push_back(item.message);
  return {{"out", w.root.string()},  {"train_frames", w.train_frames},  {"test_frames", w.test_frames},
          {"cameras", w.cameras},    {"depth_maps", w.depth_maps},      {"files", files},
          {"skipped_rows", skipped}, {"loader_report", w.loader_report}};
}

void PrintWritten(const char* command, const import::WrittenDataset& w, const import::BadRows& bad) {
  const std::string depth =
      w.depth_maps > 0 ? ", " + std::to_string(w.depth_maps) + " depth map" + (w.depth_maps == 1 ? "" : "s") : "";
  std::printf("import %s: %d train + %d test frames, %d camera%s%s -> %s (poses_train.txt%s, cameras.json)\n", command,
              w.train_frames, w.test_frames, w.cameras, w.cameras == 1 ? "" : "s", depth.c_str(),
              w.root.string().c_str(), w.test_frames > 0 ? ", poses_test.txt" : "");
  if (!bad.items().empty()) std::fprintf(stderr, "%s\n", bad.Report().c_str());
  if (!w.loader_report.empty()) std::fprintf(stderr, "%s", w.loader_report.c_str());
  std::printf("import %s: kestrel train --data %s reads it\n", command, w.root.string().c_str());
}

// ---- colmap ----

struct ColmapFlags {
  import::ColmapImportOptions options;
  SplitFlags split;
};

void RunColmap(ColmapFlags& f) {
  util::RequireOutputsApartFromInputs({{"--out", f.options.out}},
                                      {{"--model", f.options.model}, {"--images", f.options.images}});
  f.options.split = f.split.split;
  f.options.skip_bad = f.split.skip_bad;
  const import::ColmapImportReport r = import::ImportColmap(f.options);
  const import::Similarity& s = r.similarity;
  if (f.split.json) {
    nlohmann::json j = WrittenJson(r.written, r.bad);
    j["format"] = r.binary ? "binary" : "text";
    j["model_cameras"] = r.cameras;
    j["model_images"] = r.images;
    j["similarity"] = {{"scale", s.scale},
                       {"rotation", {s.rotation.w(), s.rotation.x(), s.rotation.y(), s.rotation.z()}},
                       {"translation", {s.translation.x(), s.translation.y(), s.translation.z()}},
                       {"reference_points", s.reference_points},
                       {"reference_rms_m", s.reference_rms_m},
                       {"reference_max_m", s.reference_max_m}};
    std::printf("%s\n", j.dump(2).c_str());
    return;
  }
  std::printf("import colmap: %s model %s: %d camera%s, %d images with a pose\n", r.binary ? "binary" : "text",
              f.options.model.string().c_str(), r.cameras, r.cameras == 1 ? "" : "s", r.images);
  if (s.reference_points > 0) {
    std::printf(
        "import colmap: similarity from %d reference points: scale %.6g, rotation (w x y z) %.6f %.6f %.6f %.6f, "
        "translation %.4f %.4f %.4f; residual rms %.4f m, max %.4f m\n",
        s.reference_points, s.scale, s.rotation.w(), s.rotation.x(), s.rotation.y(), s.rotation.z(), s.translation.x(),
        s.translation.y(), s.translation.z(), s.reference_rms_m, s.reference_max_m);
  } else {
    std::printf("import colmap: scale %.6g (COLMAP's world frame)\n", s.scale);
  }
  PrintWritten("colmap", r.written, r.bad);
}

void AddColmap(CLI::App* import) {
  auto f = std::make_shared<ColmapFlags>();
  CLI::App* cmd = import->add_subcommand(
      "colmap",
      "A COLMAP reconstruction (cameras and images, text or binary) as a Kestrel dataset: camera centres "
      "c = -R^T t and camera-to-world quaternions conj(q) (w >= 0), in metres and a frame of your choice by "
      "--scale or --reference; each camera's intrinsics in cameras.json");
  cmd->add_option("--model", f->options.model,
                  "COLMAP model folder (sparse/0): cameras.bin + images.bin or cameras.txt + images.txt")
      ->required()
      ->check(CLI::ExistingDirectory);
  cmd->add_option("--images", f->options.images, "The folder the model's image names are relative to")
      ->required()
      ->check(CLI::ExistingDirectory);
  cmd->add_option("--out", f->options.out, "Dataset folder to write (poses_train.txt, poses_test.txt, cameras.json)")
      ->required();
  cmd->add_option("--scale", f->options.scale,
                  "Metres per COLMAP unit (COLMAP's scale is arbitrary): centres are multiplied by it")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  cmd->add_option("--reference", f->options.reference,
                  "File of 'IMAGE_NAME X Y Z' lines: known camera centres (m) of 3 or more images in the frame you "
                  "want; the similarity (scale, rotation, translation) that fits them best is applied")
      ->check(CLI::ExistingFile)
      ->excludes("--scale");
  cmd->add_option("--depth-maps", f->options.depth_maps,
                  "COLMAP's dense/stereo/depth_maps folder: each image's NAME.geometric.bin (else .photometric.bin) "
                  "is listed in cameras.json with the factor to metres")
      ->check(CLI::ExistingDirectory);
  f->split.AddTo(cmd, true);
  cmd->callback([f] { RunColmap(*f); });
}

// ---- video ----

struct VideoFlags {
  import::VideoImportOptions options;
  SplitFlags split;
  std::string time_unit = "s", angle_unit = "deg", world = "enu";
  std::vector<std::string> position_columns = {"x", "y", "z"}, quaternion_columns = {"qw", "qx", "qy", "qz"},
                           euler_columns;
  std::vector<double> camera_to_body, intrinsics;
};

void RunVideo(VideoFlags& f) {
  util::RequireOutputsApartFromInputs({{"--out", f.options.out}},
                                      {{"--video", f.options.video}, {"--poses", f.options.poses}});
  import::VideoImportOptions& o = f.options;
  o.split = f.split.split;
  o.skip_bad = f.split.skip_bad;
  o.progress = !f.split.json;
  o.log.time_scale = import::ParseTimeUnit(f.time_unit);
  o.log.angle_unit = import::ParseAngleUnit(f.angle_unit);
  o.log.world = import::ParseWorldFrame(f.world);
  std::copy(f.position_columns.begin(), f.position_columns.end(), o.log.position_columns.begin());
  std::copy(f.quaternion_columns.begin(), f.quaternion_columns.end(), o.log.quaternion_columns.begin());
  if (!f.euler_columns.empty()) {
    o.log.euler_columns.emplace();
    std::copy(f.euler_columns.begin(), f.euler_columns.end(), o.log.euler_columns->begin());
  }
  if (!f.camera_to_body.empty()) {
    const std::vector<double>& e = f.camera_to_body;
    o.log.camera_to_body = Eigen::Quaterniond(e[0], e[1], e[2], e[3]);
    o.log.camera_in_body = Eigen::Vector3d(e[4], e[5], e[6]);
  }
  if (!f.intrinsics.empty()) o.intrinsics = {f.intrinsics[0], f.intrinsics[1], f.intrinsics[2], f.intrinsics[3]};
  const import::VideoImportReport r = import::ImportVideo(o);
  if (f.split.json) {
    nlohmann::json j = WrittenJson(r.written, r.bad);
    j["video_frames"] = r.video_frames;
    j["kept_frames"] = r.kept_frames;
    j["fps"] = r.fps;
    j["width"] = r.width;
    j["height"] = r.height;
    j["log_rows"] = r.log_rows;
    j["log_first_s"] = r.log_first_s;
    j["log_last_s"] = r.log_last_s;
    std::printf("%s\n", j.dump(2).c_str());
    return;
  }
  std::printf("import video: %s: %d frames (%dx%d, %.3f fps), %d kept (every %d, inside the log) and decoded\n",
              o.video.string().c_str(), r.video_frames, r.width, r.height, r.fps, r.kept_frames, o.frame_step);
  std::printf("import video: pose log %s: %zu rows, %.3f to %.3f s\n", o.poses.string().c_str(), r.log_rows,
              r.log_first_s, r.log_last_s);
  PrintWritten("video", r.written, r.bad);
}

void AddVideo(CLI::App* import) {
  auto f = std::make_shared<VideoFlags>();
  CLI::App* cmd = import->add_subcommand(
      "video",
      "A video and a CSV pose log as a Kestrel dataset: frames decoded by OpenCV into OUT/frames/*.png, each with "
      "the log's pose at its time (position linear, orientation slerp between the two rows around it; frames "
      "outside the log are bad rows, never extrapolated)");
  cmd->add_option("--video", f->options.video, "Video file OpenCV's VideoCapture opens")
      ->required()
      ->check(CLI::ExistingFile);
  cmd->add_option("--poses", f->options.poses,
                  "CSV pose log: a header naming the columns, then one row per pose ('#' lines are comments)")
      ->required()
      ->check(CLI::ExistingFile);
  cmd->add_option("--out", f->options.out, "Dataset folder to write (frames/, poses_train.txt, ...)")->required();
  const char* log = "Pose log";
  cmd->add_option("--time-column", f->options.log.time_column, "Column of the time")->group(log)->capture_default_str();
  cmd->add_option("--time-unit", f->time_unit, "Unit of the time column")
      ->group(log)
      ->check(CLI::IsMember({"s", "ms", "us", "ns"}))
      ->capture_default_str();
  cmd->add_option("--time-offset", f->options.time_offset,
                  "Log time (s) of the video's first frame; frame i is at i / fps + offset")
      ->group(log)
      ->capture_default_str();
  cmd->add_option("--position-columns", f->position_columns, "Columns of the body position x, y, z (m)")
      ->group(log)
      ->delimiter(',')
      ->expected(3)
      ->capture_default_str();
  CLI::Option* quaternion = cmd->add_option("--quaternion-columns", f->quaternion_columns,
                                            "Columns of the body-to-world quaternion w, x, y, z")
                                ->group(log)
                                ->delimiter(',')
                                ->expected(4)
                                ->capture_default_str();
  cmd->add_option("--euler-columns", f->euler_columns,
                  "Instead of a quaternion: three angle columns, applied as intrinsic rotations about --euler-axes "
                  "in order (aerospace: yaw,pitch,roll with zyx)")
      ->group(log)
      ->delimiter(',')
      ->expected(3)
      ->excludes(quaternion);
  cmd->add_option("--euler-axes", f->options.log.euler_axes, "Axes of the --euler-columns, in order")
      ->group(log)
      ->check(CLI::IsMember({"xyz", "xzy", "yxz", "yzx", "zxy", "zyx", "xyx", "xzx", "yxy", "yzy", "zxz", "zyz"}))
      ->capture_default_str();
  cmd->add_option("--angle-unit", f->angle_unit, "Unit of the Euler angles")
      ->group(log)
      ->check(CLI::IsMember({"deg", "rad"}))
      ->capture_default_str();
  cmd->add_option("--world", f->world,
                  "World axes of the log: enu (x east, y north, z up) or ned (x north, y east, z down); the dataset "
                  "is written in ENU")
      ->group(log)
      ->check(CLI::IsMember({"enu", "ned"}))
      ->capture_default_str();
  cmd->add_option("--camera-to-body", f->camera_to_body,
                  "Camera-to-body extrinsic qw,qx,qy,qz,x,y,z: the camera's axes (x right, y down, z forward) in "
                  "body axes, and its centre in the body frame (m); default: the log's poses are the camera's")
      ->group(log)
      ->delimiter(',')
      ->expected(7);
  const char* video = "Video";
  cmd->add_option("--fps", f->options.fps, "Frame rate (0: the video's own)")
      ->group(video)
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  cmd->add_option("--frame-step", f->options.frame_step, "Keep every N-th frame")
      ->group(video)
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  cmd->add_option("--intrinsics", f->intrinsics, "Camera fx,fy,cx,cy (pixels) for cameras.json")
      ->group(video)
      ->delimiter(',')
      ->expected(4);
  f->split.AddTo(cmd, false);
  cmd->callback([f] { RunVideo(*f); });
}

}  // namespace

void AddImportCommand(CLI::App& app) {
  CLI::App* import = app.add_subcommand(
      "import", "Make a Kestrel dataset from your own flight: a COLMAP reconstruction or a video with a pose log");
  import->require_subcommand(1);
  AddColmap(import);
  AddVideo(import);
}

}  // namespace kestrel::tools
