#include "trainer/data/camera_intrinsics.h"

#include <Eigen/Core>
#include <cmath>
#include <limits>
#include <map>
#include <nlohmann/json.hpp>
#include <sstream>
#include <stdexcept>

#include "trainer/data/text_file.h"

namespace kestrel::data {
namespace fs = std::filesystem;

CameraIntrinsics Pinhole(double fx, double fy, double cx, double cy, int64_t width, int64_t height) {
  CameraIntrinsics camera;
  camera.model = "PINHOLE";
  camera.width = width;
  camera.height = height;
  camera.fx = fx;
  camera.fy = fy;
  camera.cx = cx;
  camera.cy = cy;
  camera.params = {fx, fy, cx, cy};
  return camera;
}

CameraIntrinsics SevenScenesCamera() { return Pinhole(585, 585, 320, 240, 640, 480); }

CameraIntrinsics ForImageSize(const CameraIntrinsics& camera, int64_t width, int64_t height) {
  if (camera.width == 0 || camera.height == 0 || (camera.width == width && camera.height == height)) return camera;
  const double sx = double(width) / double(camera.width);
  const double sy = double(height) / double(camera.height);
  if (std::abs(sx / sy - 1) > 0.01) {
    throw std::runtime_error("intrinsics for " + std::to_string(camera.width) + "x" + std::to_string(camera.height) +
                             " images do not fit a " + std::to_string(width) + "x" + std::to_string(height) +
                             " image (another aspect ratio: a crop, not a resize)");
  }
  // Pixel centres at integer coordinates: the image spans [-1/2, w - 1/2], so c + 1/2 scales.
  CameraIntrinsics scaled = Pinhole(camera.fx * sx, camera.fy * sy, (camera.cx + 0.5) * sx - 0.5,
                                    (camera.cy + 0.5) * sy - 0.5, width, height);
  scaled.id = camera.id;
  return scaled;
}

const CameraIntrinsics* CameraTable::Find(const fs::path& root, const fs::path& image) const {
  // The loader gives root / name for a relative name, the name itself for an absolute one.
  auto found = image_camera.find(image.lexically_relative(root).generic_string());
  if (found == image_camera.end()) found = image_camera.find(image.generic_string());
  if (found == image_camera.end()) return nullptr;
  for (const CameraIntrinsics& camera : cameras) {
    if (camera.id == found->second) return &camera;
  }
  return nullptr;
}

CameraTable ReadCameraTable(const fs::path& root) {
  const fs::path file = root / kCameraTableFile;
  return ParseCameraTable(ReadText(file), file);
}

namespace {

[[noreturn]] void TableError(const fs::path& file, const std::string& field, const std::string& what) {
  throw std::runtime_error(file.string() + ": " + field + ": " + what);
}

// get<int64_t> truncates a fractional number and is undefined past the int64 range.
int64_t IntegerField(const nlohmann::json& value, const fs::path& file, const std::string& field) {
  if (!value.is_number_integer() ||
      (value.is_number_unsigned() && value.get<uint64_t>() > uint64_t(std::numeric_limits<int64_t>::max()))) {
    TableError(file, field, value.dump() + " is not an integer");
  }
  return value.get<int64_t>();
}

// get<double> takes true and false as numbers too.
double NumberField(const nlohmann::json& value, const fs::path& file, const std::string& field, bool positive) {
  if (!value.is_number()) TableError(file, field, value.dump() + " is not a number");
  const double number = value.get<double>();
  if (!std::isfinite(number) || (positive && number <= 0)) {
    TableError(file, field, value.dump() + (positive ? " is not a positive finite number" : " is not finite"));
  }
  return number;
}

}  // namespace

CameraTable ParseCameraTable(std::string_view text, const fs::path& file) {
  CameraTable table;
  try {
    const nlohmann::json j = nlohmann::json::parse(text);
    std::map<int64_t, size_t> index;  // camera id -> its place in `cameras`
    for (const nlohmann::json& c : j.at("cameras")) {
      const std::string at = "cameras[" + std::to_string(table.cameras.size()) + "].";
      CameraIntrinsics camera;
      camera.id = IntegerField(c.at("id"), file, at + "id");
      camera.model = c.at("model").get<std::string>();
      camera.width = IntegerField(c.at("width"), file, at + "width");
      camera.height = IntegerField(c.at("height"), file, at + "height");
      if (camera.width < 0 || camera.height < 0 || (camera.width == 0) != (camera.height == 0)) {
        TableError(file, at + "width, height",
                   std::to_string(camera.width) + " x " + std::to_string(camera.height) +
                       " is neither an image size nor 0 x 0 (the image's own)");
      }
      const nlohmann::json& params = c.at("params");
      if (!params.is_array()) TableError(file, at + "params", params.dump() + " is not an array");
      for (size_t i = 0; i < params.size(); ++i) {
        camera.params.push_back(NumberField(params[i], file, at + "params[" + std::to_string(i) + "]", false));
      }
      camera.fx = NumberField(c.at("fx"), file, at + "fx", true);
      camera.fy = NumberField(c.at("fy"), file, at + "fy", true);
      camera.cx = NumberField(c.at("cx"), file, at + "cx", false);
      camera.cy = NumberField(c.at("cy"), file, at + "cy", false);
      if (!index.emplace(camera.id, table.cameras.size()).second) {
        TableError(file, at + "id", std::to_string(camera.id) + " is the id of an earlier camera too");
      }
      table.cameras.push_back(camera);
    }
    for (const auto& [image, id] : j.at("images").items()) {
      const int64_t camera = IntegerField(id, file, "images[\"" + image + "\"]");
      if (index.count(camera) == 0) {
        TableError(file, "images[\"" + image + "\"]", "camera " + std::to_string(camera) + " is not in 'cameras'");
      }
      table.image_camera[image] = camera;
    }
  } catch (const nlohmann::json::exception& error) {
    throw std::runtime_error(file.string() + ": " + error.what());
  }
  return table;
}

CameraIntrinsics ReadCameraMatrix(const fs::path& file) { return ParseCameraMatrix(ReadText(file), file); }

CameraIntrinsics ParseCameraMatrix(std::string_view text, const fs::path& file) {
  std::istringstream in{std::string(text)};
  Eigen::Matrix3d k;
  for (int i = 0; i < 9; ++i) in >> k(i / 3, i % 3);
  if (!in || !k.allFinite() || k(0, 0) <= 0 || k(1, 1) <= 0 ||
      (k.row(2) - Eigen::RowVector3d(0, 0, 1)).cwiseAbs().maxCoeff() > 1e-9) {
    throw std::runtime_error(file.string() + ": expected the 3x3 camera matrix K (fx 0 cx, 0 fy cy, 0 0 1)");
  }
  return Pinhole(k(0, 0), k(1, 1), k(0, 2), k(1, 2));
}

std::optional<CameraIntrinsics> DatasetIntrinsics(const fs::path& root, const fs::path& image, std::string* from) {
  if (fs::exists(root / kCameraTableFile)) {
    *from = (root / kCameraTableFile).string();
    const CameraTable table = ReadCameraTable(root);
    const CameraIntrinsics* camera = table.Find(root, image);
    if (camera == nullptr) return std::nullopt;
    return *camera;
  }
  const fs::path file = root / kCameraMatrixFile;
  if (!fs::exists(file)) return std::nullopt;
  *from = file.string();
  return ReadCameraMatrix(file);
}

}  // namespace kestrel::data
