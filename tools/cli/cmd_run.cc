// kestrel run MODEL IMAGE... [--json | --jsonl] [--mode window|carried] [--window L] [--kernels NAME]
//             [--threads N]
//
// Runs the runtime on images in the order given, as a camera stream: OpenCV decodes each file
// here, the runtime sees the raw BGR pixels (and preprocesses them itself). Prints one pose per
// image: position (m) and orientation quaternion (w, x, y, z). --jsonl prints each as one JSON
// line the moment it is ready (flushed), for another program to follow.
#include <chrono>
#include <cstdio>
#include <memory>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <string>
#include <vector>

#include "kestrel/session.h"
#include "tools/cli/commands.h"
#include "tools/cli/session_flags.h"
#include "tools/host/host_session.h"
#include "trainer/data/bgr_frame.h"
#include "trainer/data/image_file.h"
#include "trainer/model_file/model_file.h"

namespace kestrel::tools {
namespace {

struct RunFlags {
  std::string model;
  std::vector<std::string> images;
  bool json = false;
  bool jsonl = false;
  SessionFlags session;
  KernelFlags kernels;
};

int Run(const RunFlags& flags) {
  SessionOptions options = flags.session.ToOptions();
  const std::unique_ptr<host::ThreadPool> workers = flags.kernels.Apply(&options);
  host::HostSession host_session(model_file::ReadFileAligned(flags.model), options, flags.model);
  Session& session = host_session.session();

  nlohmann::json poses = nlohmann::json::array();
  const auto run_start = std::chrono::steady_clock::now();
  for (size_t index = 0; index < flags.images.size(); ++index) {
    const std::string& path = flags.images[index];
    // A damaged JPEG (which OpenCV decodes with a warning only) or an image too large to
    // decode stops the run: no pose is better than a pose of that.
    const cv::Mat image = data::ReadImageFile(path, cv::IMREAD_COLOR);
    const Frame frame = data::BgrFrame(image);
    Pose pose;
    const auto start = std::chrono::steady_clock::now();
    host::CheckStatus(session.Push(frame, &pose), path);
    const auto done = std::chrono::steady_clock::now();
    const double ms = std::chrono::duration<double, std::milli>(done - start).count();
    if (flags.jsonl) {
      const nlohmann::json line = {
          {"frame", index},
          {"image", path},
          {"timestamp_s", std::chrono::duration<double>(done - run_start).count()},
          {"position", {pose.position[0], pose.position[1], pose.position[2]}},
          {"orientation", {pose.orientation[0], pose.orientation[1], pose.orientation[2], pose.orientation[3]}},
          {"latency_ms", ms}};
      std::printf("%s\n", line.dump().c_str());
      std::fflush(stdout);
    } else if (flags.json) {
      poses.push_back(
          {{"image", path},
           {"position", {pose.position[0], pose.position[1], pose.position[2]}},
           {"orientation", {pose.orientation[0], pose.orientation[1], pose.orientation[2], pose.orientation[3]}},
           {"raw", std::vector<int32_t>(pose.raw, pose.raw + 7)},
           {"ms", ms}});
    } else {
      std::printf("%s  position %.4f %.4f %.4f  orientation %.6f %.6f %.6f %.6f  (%.1f ms)\n", path.c_str(),
                  pose.position[0], pose.position[1], pose.position[2], pose.orientation[0], pose.orientation[1],
                  pose.orientation[2], pose.orientation[3], ms);
    }
  }
  if (flags.json) {
    const nlohmann::json out = {{"model", flags.model},
                                {"kernels", session.kernel_table().name},
                                {"threads", flags.kernels.threads},
                                {"head_mode", HeadModeName(session.head_mode())},
                                {"window_length", session.window_length()},
                                {"arena_bytes", host_session.arena_bytes()},
                                {"poses", poses}};
    std::printf("%s\n", out.dump(2).c_str());
  }
  return 0;
}

}  // namespace

void AddRunCommand(CLI::App& app) {
  auto flags = std::make_shared<RunFlags>();
  CLI::App* command = app.add_subcommand("run", "Run a model on images (a stream, in the order given); print poses");
  command->add_option("model", flags->model, "model file (.kestrel)")->required();
  command->add_option("images", flags->images, "image files, decoded by OpenCV")->required();
  CLI::Option* json = command->add_flag("--json", flags->json, "print JSON, once at the end");
  command
      ->add_flag("--jsonl", flags->jsonl,
                 "print one JSON line per frame as it is processed (frame, image, timestamp_s: seconds since the "
                 "run began, when the pose was ready; position; orientation; latency_ms), flushed per line")
      ->excludes(json);
  flags->session.AddTo(command);
  flags->kernels.AddTo(command);
  command->callback([flags] { ExitCode() = Run(*flags); });
}

}  // namespace kestrel::tools
