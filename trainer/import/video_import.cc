#include "trainer/import/video_import.h"

#include <cstdio>
#include <map>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/videoio.hpp>
#include <sstream>

#include "trainer/data/image_file.h"
#include "trainer/util/progress.h"

namespace kestrel::import {
namespace fs = std::filesystem;
namespace {

cv::VideoCapture Open(const fs::path& file) {
  cv::VideoCapture video(file.string());
  if (!video.isOpened()) throw std::runtime_error(file.string() + ": OpenCV cannot open the video");
  // The frame size from the container, before a frame is decoded (image_file.h's bounds).
  const auto width = static_cast<int64_t>(video.get(cv::CAP_PROP_FRAME_WIDTH));
  const auto height = static_cast<int64_t>(video.get(cv::CAP_PROP_FRAME_HEIGHT));
  if (width > 0 && height > 0) {
    const std::string problem = data::ImageSizeProblem(width, height);
    if (!problem.empty()) throw std::runtime_error(file.string() + ": frames of " + problem);
  }
  return video;
}

}  // namespace

VideoImportReport ImportVideo(const VideoImportOptions& options) {
  if (options.frame_step < 1)
    throw std::invalid_argument("--frame-step " + std::to_string(options.frame_step) + " < 1");
  if (!options.split.test_folders.empty()) {
    throw std::invalid_argument("--test-folders does not apply to one video; use --test-every");
  }
  VideoImportReport report;
  const PoseLog log = PoseLog::Read(options.poses, options.log, &report.bad);
  report.log_rows = log.rows();
  report.log_first_s = log.first_time();
  report.log_last_s = log.last_time();

  cv::VideoCapture video = Open(options.video);
  report.fps = options.fps > 0 ? options.fps : video.get(cv::CAP_PROP_FPS);
  if (!(report.fps > 0)) {
    throw std::runtime_error(options.video.string() + ": the video does not say its frame rate; give --fps");
  }
  // First pass, without decoding: which frames the log covers. Bad rows stop the import before
  // anything is written.
  std::map<int, geometry::CameraPose> poses;  // kept frame -> camera pose
  for (int index = 0; video.grab(); ++index) {
    report.video_frames = index + 1;
    if (index % options.frame_step != 0) continue;
    const double time = index / report.fps + options.time_offset;
    if (const std::optional<geometry::CameraPose> pose = log.At(time)) {
      poses.emplace(index, *pose);
      continue;
    }
    char what[192];
    std::snprintf(what, sizeof(what), "frame %d at log time %.6f s is outside the pose log (%.6f to %.6f s)", index,
                  time, log.first_time(), log.last_time());
    report.bad.Add(data::BadItemKind::kBadLabel, options.video.string() + ": " + what);
  }
  if (report.video_frames == 0) throw std::runtime_error(options.video.string() + ": no frame in the video");
  report.bad.Check("video " + options.video.string() + " with pose log " + options.poses.string(), options.skip_bad);
  if (poses.empty()) throw std::runtime_error(options.video.string() + ": no frame lies inside the pose log");

  // Second pass: decode and write the kept frames.
  video = Open(options.video);
  std::optional<util::Progress> progress;
  if (options.progress) progress.emplace("decoding", report.video_frames, "frame");
  const fs::path frames_dir = options.out / "frames";
  fs::create_directories(frames_dir);
  std::vector<ImportedFrame> frames;
  cv::Mat image;
  for (int index = 0; index < report.video_frames; ++index) {
    if (!video.read(image)) {
      throw std::runtime_error(options.video.string() + ": frame " + std::to_string(index) + " does not decode");
    }
    if (progress) progress->Update(index + 1);
    const auto pose = poses.find(index);
    if (pose == poses.end()) continue;
    report.width = image.cols;
    report.height = image.rows;
    char name[32];
    std::snprintf(name, sizeof(name), "frame-%06d.png", index);
    ImportedFrame frame;
    frame.image = frames_dir / name;
    frame.folder = "frames";
    frame.pose = pose->second;
    frame.camera_id = options.intrinsics ? 1 : 0;
    if (!cv::imwrite(frame.image.string(), image)) throw std::runtime_error(frame.image.string() + ": cannot write");
    frames.push_back(frame);
  }
  if (progress) progress->Finish();
  report.kept_frames = static_cast<int>(frames.size());

  std::vector<data::CameraIntrinsics> cameras;
  if (options.intrinsics) {
    const std::array<double, 4>& k = *options.intrinsics;
    cameras.push_back(data::CameraIntrinsics{
        1, "PINHOLE", report.width, report.height, {k[0], k[1], k[2], k[3]}, k[0], k[1], k[2], k[3]});
  }
  report.written = WriteImportedDataset(options.out, std::move(frames), cameras, options.split, options.skip_bad);
  return report;
}

}  // namespace kestrel::import
