// `kestrel stream`: any dataset's frames as a raw frame stream (docs/frame-stream.md), with their
// ground-truth poses, so kestrel-fw-sim replays real frames (redkitchen, your own flight).
#include <cmath>
#include <cstdio>
#include <memory>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <string>
#include <vector>

#include "tools/cli/commands.h"
#include "tools/synth/frame_stream.h"
#include "trainer/data/camera_intrinsics.h"
#include "trainer/data/dataset.h"
#include "trainer/data/image_file.h"
#include "trainer/util/output_paths.h"
#include "trainer/util/progress.h"

namespace kestrel::tools {
namespace {

struct StreamFlags {
  std::string data, out, split = "test", format = "auto", pixel_format = "rgb";
  double rate = 30.0;
  int row_align = 32;
  int max_frames = 0;
  std::vector<double> intrinsics;
  bool skip_bad = false;
  bool json = false;
};

PixelFormat ParsePixelFormat(const std::string& name) {
  if (name == "bgr") return PixelFormat::kBgr888;
  if (name == "gray") return PixelFormat::kGray8;
  return PixelFormat::kRgb888;
}

void Run(const StreamFlags& f) {
  util::RequireOutputsApartFromInputs({{"--out", f.out}}, {{"--data", f.data, /*folder_contents=*/true}});
  util::RequireWritableOutputs({{"--out", f.out}});
  data::LoadOptions load;
  load.skip_bad = f.skip_bad;
  data::Dataset dataset =
      data::LoadDataset(f.data, data::ParseSplit(f.split), data::ParseDatasetFormat(f.format), load);
  const std::string skipped = data::SkippedReport(dataset);
  if (!skipped.empty()) std::fprintf(stderr, "%s\n", skipped.c_str());
  if (f.max_frames > 0 && dataset.frames.size() > size_t(f.max_frames)) dataset.frames.resize(size_t(f.max_frames));

  const cv::Mat first = data::ReadImageFile(dataset.frames[0].image, cv::IMREAD_COLOR);
  synth::PinholeCamera camera = synth::PinholeCamera::Centred(first.cols, first.rows);
  std::string intrinsics_from = "default (7-Scenes' field of view, centred)";
  if (!f.intrinsics.empty()) {
    camera.fx = f.intrinsics[0];
    camera.fy = f.intrinsics[1];
    camera.cx = f.intrinsics[2];
    camera.cy = f.intrinsics[3];
    intrinsics_from = "--intrinsics";
  } else if (const auto k = data::DatasetIntrinsics(f.data, dataset.frames[0].image, &intrinsics_from)) {
    camera.fx = k->fx;
    camera.fy = k->fy;
    camera.cx = k->cx;
    camera.cy = k->cy;
  }

  synth::FrameStreamWriter writer(f.out, camera, ParsePixelFormat(f.pixel_format), f.row_align, f.rate);
  util::Progress progress("stream", int64_t(dataset.frames.size()), "frame");
  // Frame periods so far: one per frame, and one more before each new sequence (a recording,
  // or the part after frames --skip-bad left out), which kestrel-fw-sim sees as a missing frame
  // and resets its head for (--gap-reset 1), as training and kestrel compare reset it.
  int64_t periods = 0;
  for (size_t i = 0; i < dataset.frames.size(); ++i, ++periods) {
    const data::FrameRecord& frame = dataset.frames[i];
    // A damaged JPEG (OpenCV decodes it with a warning only) stops the stream.
    const cv::Mat image = i == 0 ? first : data::ReadImageFile(frame.image, cv::IMREAD_COLOR);
    if (image.cols != camera.width || image.rows != camera.height) {
      throw std::runtime_error(frame.image.string() + ": " + std::to_string(image.cols) + "x" +
                               std::to_string(image.rows) + ", the stream's frames are " +
                               std::to_string(camera.width) + "x" + std::to_string(camera.height) +
                               " (a stream holds frames of one size)");
    }
    if (i > 0 && !data::InOneSequence(dataset.frames[i - 1], frame)) ++periods;
    writer.Add(image, static_cast<uint64_t>(std::llround(double(periods) * 1e6 / f.rate)), &frame.pose);
    progress.Update(int64_t(i + 1));
  }
  writer.Finish();
  progress.Finish();
  if (f.json) {
    const nlohmann::json j = {{"out", f.out},
                              {"data", f.data},
                              {"split", f.split},
                              {"frames", writer.frames()},
                              {"width", camera.width},
                              {"height", camera.height},
                              {"pixel_format", f.pixel_format},
                              {"stride_bytes", writer.stride_bytes()},
                              {"rate_hz", f.rate},
                              {"bytes", writer.bytes()},
                              {"fx", camera.fx},
                              {"fy", camera.fy},
                              {"cx", camera.cx},
                              {"cy", camera.cy},
                              {"intrinsics_from", intrinsics_from},
                              {"skipped_items", dataset.skipped.size()}};
    std::printf("%s\n", j.dump(2).c_str());
    return;
  }
  std::printf("stream: %d frames of %s (%s split), %dx%d %s at %.3g Hz, ground truth in every record -> %s (%.1f MB)\n",
              writer.frames(), f.data.c_str(), f.split.c_str(), camera.width, camera.height, f.pixel_format.c_str(),
              f.rate, f.out.c_str(), writer.bytes() / 1e6);
  std::printf("stream: intrinsics fx %.3f fy %.3f cx %.3f cy %.3f from %s\n", camera.fx, camera.fy, camera.cx,
              camera.cy, intrinsics_from.c_str());
  std::printf("stream: replay with kestrel-fw-sim --model MODEL --stream %s\n", f.out.c_str());
}

}  // namespace

void AddStreamCommand(CLI::App& app) {
  auto f = std::make_shared<StreamFlags>();
  CLI::App* cmd = app.add_subcommand(
      "stream",
      "Write a dataset split's frames (any format: 7-Scenes, Cambridge, pose list, an import) as a raw frame stream "
      "(docs/frame-stream.md) with each frame's ground-truth pose, for kestrel-fw-sim to replay");
  cmd->add_option("--data", f->data, "Dataset folder")->required()->check(CLI::ExistingDirectory);
  cmd->add_option("--out", f->out, "Frame stream to write (.kstream)")->required();
  cmd->add_option("--split", f->split, "Split to stream")
      ->check(CLI::IsMember({"train", "test", "all"}))
      ->capture_default_str();
  cmd->add_option("--format", f->format, "Dataset format")
      ->check(CLI::IsMember({"auto", "7scenes", "cambridge", "list"}))
      ->capture_default_str();
  cmd->add_option("--rate", f->rate,
                  "Camera rate written into the stream (Hz): frames follow each other at 1 / rate in dataset order, "
                  "with one missing frame period before each new recording")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  cmd->add_option("--pixel-format", f->pixel_format, "Pixels of the stream")
      ->check(CLI::IsMember({"rgb", "bgr", "gray"}))
      ->capture_default_str();
  cmd->add_option("--row-align", f->row_align, "Rows padded with zeros to a multiple of N bytes")
      ->check(CLI::Range(1, 4096))
      ->capture_default_str();
  cmd->add_option("--max-frames", f->max_frames, "Stream only the first N frames of the split (0: all)")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  cmd->add_option("--intrinsics", f->intrinsics,
                  "Camera fx,fy,cx,cy (pixels) for the stream's header; default: the dataset's cameras.json or "
                  "camera-intrinsics.txt, else 7-Scenes' field of view")
      ->delimiter(',')
      ->expected(4);
  cmd->add_flag("--skip-bad", f->skip_bad, "Leave out frames with a bad label or image instead of failing");
  cmd->add_flag("--json", f->json, "Print the summary as JSON");
  cmd->callback([f] { Run(*f); });
}

}  // namespace kestrel::tools
