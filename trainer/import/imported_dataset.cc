#include "trainer/import/imported_dataset.h"

#include <algorithm>
#include <cctype>
#include <cstdio>
#include <fstream>
#include <nlohmann/json.hpp>
#include <set>
#include <stdexcept>

#include "trainer/data/dataset.h"
#include "trainer/util/atomic_file.h"

namespace kestrel::import {
namespace fs = std::filesystem;
namespace {

fs::path Normal(const fs::path& path) { return fs::absolute(path).lexically_normal(); }

// How a pose list names `image`: relative to the list's folder `root`, unless the two share no
// folder below the file system's root (/data/... and /tmp/...): then absolute.
std::string ListName(const fs::path& image, const fs::path& root) {
  const fs::path absolute = Normal(image);
  const auto top = [](const fs::path& p) {
    return p.relative_path().empty() ? fs::path() : *p.relative_path().begin();
  };
  if (top(absolute) != top(root)) return absolute.generic_string();
  return absolute.lexically_relative(root).generic_string();
}

std::string PoseLine(const std::string& image, const geometry::CameraPose& pose) {
  const Eigen::Quaterniond q = geometry::CanonicalQuaternion(pose.orientation);
  std::string line = image;
  for (const double v : {pose.position.x(), pose.position.y(), pose.position.z(), q.w(), q.x(), q.y(), q.z()}) {
    char number[32];
    std::snprintf(number, sizeof(number), " %.17g", v + 0.0);  // + 0.0: -0 prints as 0
    line += number;
  }
  return line + "\n";
}

constexpr const char* kPoseListHeader =
    "# image x y z qw qx qy qz: camera centre (m) and camera-to-world quaternion (docs/datasets.md)\n";

}  // namespace

WrittenDataset WriteImportedDataset(const fs::path& out, std::vector<ImportedFrame> frames,
                                    const std::vector<data::CameraIntrinsics>& cameras, const SplitOptions& split,
                                    bool skip_bad) {
  if (split.test_every < 0) throw std::invalid_argument("--test-every " + std::to_string(split.test_every) + " < 0");
  if (split.test_every > 0 && !split.test_folders.empty()) {
    throw std::invalid_argument("split: give --test-every or --test-folders, not both");
  }
  if (frames.empty()) throw std::runtime_error(out.string() + ": no frames to write");
  std::stable_sort(frames.begin(), frames.end(), [](const ImportedFrame& a, const ImportedFrame& b) {
    if (a.folder != b.folder) return data::NaturalLess(a.folder, b.folder);
    return data::FrameNumberFromName(a.image) < data::FrameNumberFromName(b.image);
  });
  fs::create_directories(out);
  const fs::path root = Normal(out);
  std::set<std::string> named;
  std::set<std::string> folders_seen;
  std::string train = kPoseListHeader, test = kPoseListHeader;
  nlohmann::json images = nlohmann::json::object(), depth_maps = nlohmann::json::object();
  WrittenDataset written;
  written.root = out;
  for (size_t i = 0; i < frames.size(); ++i) {
    const ImportedFrame& frame = frames[i];
    const std::string name = ListName(frame.image, root);
    if (std::any_of(name.begin(), name.end(), [](unsigned char c) { return std::isspace(c) != 0; })) {
      throw std::runtime_error("image '" + name + "' has white space in its path, which a pose list cannot hold");
    }
    if (!named.insert(name).second) throw std::runtime_error("image '" + name + "' is imported twice");
    folders_seen.insert(frame.folder);
    const bool is_test = split.test_every > 0 ? i % size_t(split.test_every) == 0
                                              : std::find(split.test_folders.begin(), split.test_folders.end(),
                                                          frame.folder) != split.test_folders.end();
    (is_test ? test : train) += PoseLine(name, frame.pose);
    (is_test ? written.test_frames : written.train_frames) += 1;
    if (frame.camera_id != 0) images[name] = frame.camera_id;
    if (!frame.depth_map.empty()) {
      depth_maps[name] = {{"file", ListName(frame.depth_map, root)}, {"scale", frame.depth_scale}};
      ++written.depth_maps;
    }
  }
  for (const std::string& folder : split.test_folders) {
    if (folders_seen.count(folder) == 0) {
      std::string known;
      for (const std::string& f : folders_seen) known += (known.empty() ? "'" : ", '") + f + "'";
      throw std::runtime_error("--test-folders: no image is in folder '" + folder + "' (folders: " + known + ")");
    }
  }
  if (written.train_frames == 0) throw std::runtime_error("split: every frame is a test frame; nothing to train on");
  nlohmann::json table = {{"cameras", nlohmann::json::array()}, {"images", images}};
  if (written.depth_maps > 0) table["depth_maps"] = depth_maps;
  for (const data::CameraIntrinsics& c : cameras) {
    table["cameras"].push_back({{"id", c.id},
                                {"model", c.model},
                                {"width", c.width},
                                {"height", c.height},
                                {"params", c.params},
                                {"fx", c.fx},
                                {"fy", c.fy},
                                {"cx", c.cx},
                                {"cy", c.cy}});
  }
  written.cameras = static_cast<int>(cameras.size());
  const auto write = [&](const char* file, const std::string& text) {
    util::WriteFileAtomically(out / file, text);
    written.files.push_back(out / file);
  };
  write("poses_train.txt", train);
  // What an earlier import (or a hand-written list) left in the folder would be read as well.
  std::error_code ignored;
  fs::remove(out / "poses.txt", ignored);
  if (written.test_frames > 0) {
    write("poses_test.txt", test);
  } else {
    fs::remove(out / "poses_test.txt", ignored);
  }
  write(data::kCameraTableFile, table.dump(1) + "\n");

  data::LoadOptions load;
  load.skip_bad = skip_bad;
  for (const data::Split part : {data::Split::kTrain, data::Split::kTest}) {
    if (part == data::Split::kTest && written.test_frames == 0) continue;
    const std::string report = data::SkippedReport(data::LoadDataset(out, part, data::DatasetFormat::kPoseList, load));
    written.loader_report += report.empty() ? "" : report + "\n";
  }
  return written;
}

}  // namespace kestrel::import
