#include "trainer/import/colmap_model.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <fstream>
#include <map>
#include <sstream>

#include "trainer/data/text_file.h"

namespace kestrel::import {
namespace fs = std::filesystem;
namespace {

// A quaternion further than this from unit length is a bad row (COLMAP writes 17 digits).
constexpr double kQuaternionNormTolerance = 1e-3;

// COLMAP's camera models (colmap/src/colmap/sensor/models.h): id, name, parameter count, and
// whether the model has one focal length (f, cx, cy, ...) or two (fx, fy, cx, cy, ...).
struct CameraModel {
  int id;
  const char* name;
  size_t params;
  bool one_focal;
};
constexpr std::array<CameraModel, 11> kCameraModels = {{
    {0, "SIMPLE_PINHOLE", 3, true},
    {1, "PINHOLE", 4, false},
    {2, "SIMPLE_RADIAL", 4, true},
    {3, "RADIAL", 5, true},
    {4, "OPENCV", 8, false},
    {5, "OPENCV_FISHEYE", 8, false},
    {6, "FULL_OPENCV", 12, false},
    {7, "FOV", 5, false},
    {8, "SIMPLE_RADIAL_FISHEYE", 4, true},
    {9, "RADIAL_FISHEYE", 5, true},
    {10, "THIN_PRISM_FISHEYE", 12, false},
}};

std::string ModelNames() {
  std::string names;
  for (const CameraModel& m : kCameraModels) names += (names.empty() ? "" : ", ") + std::string(m.name);
  return names;
}

// Fills the pinhole part from the parameters; the message says what is wrong, or "".
std::string SetPinhole(const CameraModel& model, data::CameraIntrinsics* camera) {
  if (camera->params.size() != model.params) {
    return "camera model " + std::string(model.name) + " has " + std::to_string(model.params) + " parameters, found " +
           std::to_string(camera->params.size());
  }
  if (camera->width <= 0 || camera->height <= 0)
    return "camera size " + std::to_string(camera->width) + "x" + std::to_string(camera->height) + " is not positive";
  const std::vector<double>& p = camera->params;
  camera->model = model.name;
  camera->fx = p[0];
  camera->fy = model.one_focal ? p[0] : p[1];
  camera->cx = model.one_focal ? p[1] : p[2];
  camera->cy = model.one_focal ? p[2] : p[3];
  if (!(camera->fx > 0) || !(camera->fy > 0)) return "focal length is not positive";
  return "";
}

// What is wrong with an image's pose and camera ("" when nothing).
std::string ImageProblem(const ColmapImage& image, const std::map<int64_t, size_t>& cameras) {
  const double norm = image.world_to_camera.norm();
  if (std::abs(norm - 1.0) > kQuaternionNormTolerance) {
    std::ostringstream what;
    what << "image " << image.id << " ('" << image.name << "'): quaternion has norm " << norm << ", expected 1";
    return what.str();
  }
  if (cameras.count(image.camera_id) == 0) {
    return "image " + std::to_string(image.id) + " ('" + image.name + "'): camera " + std::to_string(image.camera_id) +
           " is not in the model's cameras";
  }
  if (image.name.empty()) return "image " + std::to_string(image.id) + " has no name";
  return "";
}

// ---- text ----

bool IsComment(const std::string& line) {
  const size_t first = line.find_first_not_of(" \t");
  return first == std::string::npos || line[first] == '#';
}

int64_t ParseId(const std::string& token, const fs::path& file, int line, const std::string& field) {
  const double value = ParseRowNumber(token, file, line, field);
  if (value != std::floor(value) || value < 0 || value > 9.0e15) {
    throw RowError(data::BadItemKind::kBadLabel,
                   AtLine(file, line, field + ": '" + token + "' is not a non-negative integer"));
  }
  return static_cast<int64_t>(value);
}

std::vector<data::CameraIntrinsics> ReadCamerasText(const fs::path& file, BadRows* bad) {
  const std::vector<std::string> lines = data::ReadLines(file);
  std::vector<data::CameraIntrinsics> cameras;
  for (size_t i = 0; i < lines.size(); ++i) {
    if (IsComment(lines[i])) continue;
    const int line = int(i + 1);
    const std::vector<std::string> t = data::Tokens(lines[i]);
    try {
      if (t.size() < 4) {
        throw RowError(
            data::BadItemKind::kBadLabel,
            AtLine(file, line,
                   "expected 'CAMERA_ID MODEL WIDTH HEIGHT PARAMS...', found " + std::to_string(t.size()) + " fields"));
      }
      data::CameraIntrinsics camera;
      camera.id = ParseId(t[0], file, line, "CAMERA_ID");
      camera.width = ParseId(t[2], file, line, "WIDTH");
      camera.height = ParseId(t[3], file, line, "HEIGHT");
      for (size_t p = 4; p < t.size(); ++p) {
        camera.params.push_back(ParseRowNumber(t[p], file, line, "PARAMS[" + std::to_string(p - 4) + "]"));
      }
      const CameraModel* model = nullptr;
      for (const CameraModel& m : kCameraModels) model = t[1] == m.name ? &m : model;
      if (model == nullptr) {
        throw RowError(data::BadItemKind::kBadLabel,
                       AtLine(file, line, "unknown camera model '" + t[1] + "' (" + ModelNames() + ")"));
      }
      const std::string problem = SetPinhole(*model, &camera);
      if (!problem.empty()) throw RowError(data::BadItemKind::kBadLabel, AtLine(file, line, problem));
      cameras.push_back(camera);
    } catch (const RowError& error) {
      bad->Add(error);
    }
  }
  return cameras;
}

std::vector<ColmapImage> ReadImagesText(const fs::path& file, BadRows* bad) {
  const std::vector<std::string> lines = data::ReadLines(file);
  std::vector<ColmapImage> images;
  for (size_t i = 0; i < lines.size(); ++i) {
    if (IsComment(lines[i])) continue;
    const int line = int(i + 1);
    ++i;  // the image's 2D points follow on the next line (empty for none)
    const std::vector<std::string> t = data::Tokens(lines[line - 1]);
    try {
      if (t.size() != 10) {
        throw RowError(data::BadItemKind::kBadLabel,
                       AtLine(file, line,
                              "expected 'IMAGE_ID QW QX QY QZ TX TY TZ CAMERA_ID NAME' (10 fields), found " +
                                  std::to_string(t.size()) + " fields"));
      }
      ColmapImage image;
      image.id = ParseId(t[0], file, line, "IMAGE_ID");
      image.world_to_camera =
          Eigen::Quaterniond(ParseRowNumber(t[1], file, line, "QW"), ParseRowNumber(t[2], file, line, "QX"),
                             ParseRowNumber(t[3], file, line, "QY"), ParseRowNumber(t[4], file, line, "QZ"));
      image.translation =
          Eigen::Vector3d(ParseRowNumber(t[5], file, line, "TX"), ParseRowNumber(t[6], file, line, "TY"),
                          ParseRowNumber(t[7], file, line, "TZ"));
      image.camera_id = ParseId(t[8], file, line, "CAMERA_ID");
      image.name = t[9];
      image.where = LineOf(file, line);
      images.push_back(image);
    } catch (const RowError& error) {
      bad->Add(error);
    }
  }
  return images;
}

// ---- binary ----

// Reads a little-endian binary file front to back; running past its end throws, naming the
// byte offset and the field.
class BinaryFile {
 public:
  explicit BinaryFile(const fs::path& file) : file_(file) {
    std::ifstream in(file, std::ios::binary);
    if (!in) throw std::runtime_error(file.string() + ": cannot open file");
    bytes_.assign(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
  }
  uint64_t offset() const { return offset_; }
  bool at_end() const { return offset_ == bytes_.size(); }
  const fs::path& file() const { return file_; }

  template <typename T>
  T Read(const char* field) {
    Need(sizeof(T), field);
    T value;
    std::memcpy(&value, bytes_.data() + offset_, sizeof(T));  // a little-endian host (docs/architecture.md, "Targets")
    offset_ += sizeof(T);
    return value;
  }
  std::string ReadName(const char* field) {
    const size_t end = bytes_.find('\0', offset_);
    if (end == std::string::npos) Fail(field, "no NUL byte before the end of the file (truncated)");
    std::string name = bytes_.substr(offset_, end - offset_);
    offset_ = end + 1;
    return name;
  }
  void Skip(uint64_t count, uint64_t size, const char* field) {
    if (size != 0 && count > (bytes_.size() - offset_) / size) Fail(field, "runs past the end of the file (truncated)");
    offset_ += count * size;
  }

 private:
  void Need(size_t bytes, const char* field) const {
    if (bytes_.size() - offset_ < bytes) Fail(field, "the file ends here (truncated)");
  }
  [[noreturn]] void Fail(const char* field, const std::string& what) const {
    throw std::runtime_error(AtByte(file_, offset_, std::string(field) + ": " + what));
  }

  fs::path file_;
  std::string bytes_;
  uint64_t offset_ = 0;
};

std::vector<data::CameraIntrinsics> ReadCamerasBinary(const fs::path& path, BadRows* bad) {
  BinaryFile file(path);
  const uint64_t count = file.Read<uint64_t>("camera count");
  std::vector<data::CameraIntrinsics> cameras;
  for (uint64_t i = 0; i < count; ++i) {
    const uint64_t start = file.offset();
    data::CameraIntrinsics camera;
    camera.id = file.Read<int32_t>("camera id");
    const int32_t model_id = file.Read<int32_t>("camera model id");
    camera.width = static_cast<int64_t>(file.Read<uint64_t>("width"));
    camera.height = static_cast<int64_t>(file.Read<uint64_t>("height"));
    const CameraModel* model = nullptr;
    for (const CameraModel& m : kCameraModels) model = model_id == m.id ? &m : model;
    if (model == nullptr) {
      // The parameter count depends on the model: the rest of the file cannot be read.
      throw std::runtime_error(AtByte(path, start,
                                      "camera " + std::to_string(camera.id) + ": unknown camera model id " +
                                          std::to_string(model_id) + " (0 to 10)"));
    }
    for (size_t p = 0; p < model->params; ++p) camera.params.push_back(file.Read<double>("camera parameter"));
    std::string problem = SetPinhole(*model, &camera);
    if (problem.empty() &&
        !std::all_of(camera.params.begin(), camera.params.end(), [](double p) { return std::isfinite(p); })) {
      problem = "a camera parameter is not finite";
    }
    if (problem.empty()) {
      cameras.push_back(camera);
    } else {
      bad->Add(data::BadItemKind::kBadLabel,
               AtByte(path, start, "camera " + std::to_string(camera.id) + ": " + problem));
    }
  }
  if (!file.at_end()) throw std::runtime_error(AtByte(path, file.offset(), "bytes after the last camera"));
  return cameras;
}

std::vector<ColmapImage> ReadImagesBinary(const fs::path& path, BadRows* bad) {
  BinaryFile file(path);
  const uint64_t count = file.Read<uint64_t>("image count");
  std::vector<ColmapImage> images;
  for (uint64_t i = 0; i < count; ++i) {
    const uint64_t start = file.offset();
    ColmapImage image;
    image.id = file.Read<int32_t>("image id");
    double q[4], t[3];
    for (double& v : q) v = file.Read<double>("quaternion");
    for (double& v : t) v = file.Read<double>("translation");
    image.world_to_camera = Eigen::Quaterniond(q[0], q[1], q[2], q[3]);
    image.translation = Eigen::Vector3d(t[0], t[1], t[2]);
    image.camera_id = file.Read<int32_t>("camera id");
    image.name = file.ReadName("image name");
    file.Skip(file.Read<uint64_t>("2D point count"), 24, "2D points");
    image.where = ByteOf(path, start);
    const bool finite = std::isfinite(image.world_to_camera.coeffs().sum() + image.translation.sum());
    if (finite) {
      images.push_back(image);
    } else {
      bad->Add(data::BadItemKind::kBadLabel,
               AtByte(path, start, "image " + std::to_string(image.id) + ": a pose number is not finite"));
    }
  }
  if (!file.at_end()) throw std::runtime_error(AtByte(path, file.offset(), "bytes after the last image"));
  return images;
}

}  // namespace

fs::path FindDepthMap(const fs::path& dir, const std::string& name) {
  fs::path file;
  for (const char* kind : {".geometric.bin", ".photometric.bin"}) {
    if (file.empty() && fs::is_regular_file(dir / (name + kind))) file = dir / (name + kind);
  }
  if (file.empty()) return file;
  std::ifstream in(file, std::ios::binary);
  uint64_t size[3] = {0, 0, 0};
  char separator = 0;
  for (uint64_t& value : size) {
    in >> value;
    in.get(separator);
    if (!in || separator != '&') {
      throw RowError(data::BadItemKind::kCorruptImage,
                     file.string() + ": not a COLMAP depth map (expected a 'WIDTH&HEIGHT&1&' header)");
    }
  }
  const uint64_t header = static_cast<uint64_t>(in.tellg());
  const uint64_t expected = header + 4 * size[0] * size[1] * size[2];
  if (size[2] != 1 || size[0] == 0 || size[1] == 0 || fs::file_size(file) != expected) {
    throw RowError(data::BadItemKind::kCorruptImage,
                   file.string() + ": depth map " + std::to_string(size[0]) + "x" + std::to_string(size[1]) + "x" +
                       std::to_string(size[2]) + " should be " + std::to_string(expected) +
                       " bytes with one channel, is " + std::to_string(fs::file_size(file)));
  }
  return file;
}

ColmapModel ReadColmapModel(const fs::path& dir, BadRows* bad) {
  ColmapModel model;
  model.binary = fs::exists(dir / "cameras.bin") && fs::exists(dir / "images.bin");
  if (!model.binary && !(fs::exists(dir / "cameras.txt") && fs::exists(dir / "images.txt"))) {
    throw std::runtime_error(dir.string() +
                             ": not a COLMAP model: expected cameras.bin and images.bin, or cameras.txt and images.txt "
                             "(COLMAP's sparse/0 folder)");
  }
  const fs::path images_file = dir / (model.binary ? "images.bin" : "images.txt");
  model.cameras =
      model.binary ? ReadCamerasBinary(dir / "cameras.bin", bad) : ReadCamerasText(dir / "cameras.txt", bad);
  const std::vector<ColmapImage> images =
      model.binary ? ReadImagesBinary(images_file, bad) : ReadImagesText(images_file, bad);
  std::map<int64_t, size_t> cameras;
  for (size_t i = 0; i < model.cameras.size(); ++i) {
    if (!cameras.emplace(model.cameras[i].id, i).second) {
      throw std::runtime_error(dir.string() + ": camera id " + std::to_string(model.cameras[i].id) +
                               " appears twice in the cameras file");
    }
  }
  for (const ColmapImage& image : images) {
    const std::string problem = ImageProblem(image, cameras);
    if (problem.empty()) {
      model.images.push_back(image);
    } else {
      bad->Add(data::BadItemKind::kBadLabel, image.where + ": " + problem);
    }
  }
  return model;
}

}  // namespace kestrel::import
