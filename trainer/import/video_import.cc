#include "trainer/import/video_import.h"

#include <cstdio>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/videoio.hpp>
#include <sstream>

#include "trainer/util/progress.h"

namespace kestrel::import {
namespace fs = std::filesystem;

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

  cv::VideoCapture video(options.video.string());
  if (!video.isOpened()) throw std::runtime_error(options.video.string() + ": OpenCV cannot open the video");
  report.fps = options.fps > 0 ? options.fps : video.get(cv::CAP_PROP_FPS);
  if (!(report.fps > 0)) {
    throw std::runtime_error(options.video.string() + ": the video does not say its frame rate; give --fps");
  }
  const double frame_count = video.get(cv::CAP_PROP_FRAME_COUNT);
  std::optional<util::Progress> progress;
  if (options.progress) progress.emplace("decoding", frame_count > 0 ? int64_t(frame_count) : 0, "frame");

  const fs::path frames_dir = options.out / "frames";
  fs::create_directories(frames_dir);
  std::vector<ImportedFrame> frames;
  cv::Mat image;
  for (int index = 0; video.read(image); ++index) {
    ++report.decoded_frames;
    if (progress) progress->Update(report.decoded_frames);
    if (index % options.frame_step != 0) continue;
    report.width = image.cols;
    report.height = image.rows;
    const double time = index / report.fps + options.time_offset;
    const std::optional<geometry::CameraPose> pose = log.At(time);
    if (!pose) {
      char what[192];
      std::snprintf(what, sizeof(what), "frame %d at log time %.6f s is outside the pose log (%.6f to %.6f s)", index,
                    time, log.first_time(), log.last_time());
      report.bad.Add(data::BadItemKind::kBadLabel, options.video.string() + ": " + what);
      continue;
    }
    char name[32];
    std::snprintf(name, sizeof(name), "frame-%06d.png", index);
    ImportedFrame frame;
    frame.image = frames_dir / name;
    frame.folder = "frames";
    frame.pose = *pose;
    frame.camera_id = options.intrinsics ? 1 : 0;
    if (!cv::imwrite(frame.image.string(), image)) throw std::runtime_error(frame.image.string() + ": cannot write");
    frames.push_back(frame);
  }
  if (progress) progress->Finish();
  if (report.decoded_frames == 0) throw std::runtime_error(options.video.string() + ": no frame decodes");
  report.kept_frames = static_cast<int>(frames.size());
  report.bad.Check("video " + options.video.string() + " with pose log " + options.poses.string(), options.skip_bad);

  std::vector<CameraIntrinsics> cameras;
  if (options.intrinsics) {
    const std::array<double, 4>& k = *options.intrinsics;
    cameras.push_back(
        CameraIntrinsics{1, "PINHOLE", report.width, report.height, {k[0], k[1], k[2], k[3]}, k[0], k[1], k[2], k[3]});
  }
  report.written = WriteImportedDataset(options.out, std::move(frames), cameras, options.split, options.skip_bad);
  return report;
}

}  // namespace kestrel::import
