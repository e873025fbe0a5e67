#include "trainer/import/colmap_import.h"

#include <Eigen/Geometry>
#include <Eigen/SVD>
#include <cmath>
#include <map>

#include "trainer/data/text_file.h"
#include "trainer/import/colmap_model.h"

namespace kestrel::import {
namespace fs = std::filesystem;
namespace {

// Reference points closer to one line than this (second singular value of the centred points
// over the first) do not fix a rotation.
constexpr double kCollinearRatio = 1e-6;

// "NAME X Y Z" lines ('#' comments) -> image name -> point.
std::map<std::string, Eigen::Vector3d> ReadReferencePoints(const fs::path& file) {
  const std::vector<std::string> lines = data::ReadLines(file);
  std::map<std::string, Eigen::Vector3d> points;
  for (size_t i = 0; i < lines.size(); ++i) {
    const int line = int(i + 1);
    const std::vector<std::string> t = data::Tokens(lines[i]);
    if (t.empty() || t[0][0] == '#') continue;
    if (t.size() != 4) {
      throw std::runtime_error(
          AtLine(file, line, "expected 'NAME X Y Z', found " + std::to_string(t.size()) + " fields"));
    }
    const Eigen::Vector3d p(ParseRowNumber(t[1], file, line, "X"), ParseRowNumber(t[2], file, line, "Y"),
                            ParseRowNumber(t[3], file, line, "Z"));
    if (!points.emplace(t[0], p).second) throw std::runtime_error(AtLine(file, line, "image '" + t[0] + "' again"));
  }
  return points;
}

// The similarity that takes the COLMAP centres of the reference images onto the reference
// points (least squares, Umeyama 1991 via Eigen::umeyama).
Similarity FitSimilarity(const fs::path& file, const std::vector<ImportedFrame>& frames,
                         const std::vector<std::string>& names) {
  const std::map<std::string, Eigen::Vector3d> points = ReadReferencePoints(file);
  Eigen::Matrix3Xd from(3, points.size()), to(3, points.size());
  int n = 0;
  for (const auto& [name, point] : points) {
    size_t i = 0;
    while (i < names.size() && names[i] != name) ++i;
    if (i == names.size()) {
      throw std::runtime_error(file.string() + ": image '" + name + "' is not a (usable) image of the model");
    }
    from.col(n) = frames[i].pose.position;
    to.col(n) = point;
    ++n;
  }
  if (n < 3) throw std::runtime_error(file.string() + ": " + std::to_string(n) + " reference points, need at least 3");
  const Eigen::Matrix3Xd centred = from.colwise() - from.rowwise().mean();
  const Eigen::Vector3d spread = centred.jacobiSvd().singularValues();
  if (!(spread[1] > kCollinearRatio * spread[0])) {
    throw std::runtime_error(file.string() + ": the reference images' cameras lie on one line: no rotation follows");
  }
  const Eigen::Matrix4d t = Eigen::umeyama(from, to, true);
  Similarity s;
  const Eigen::Matrix3d scaled = t.topLeftCorner<3, 3>();
  s.scale = std::cbrt(scaled.determinant());
  s.rotation = Eigen::Quaterniond(Eigen::Matrix3d(scaled / s.scale));
  s.translation = t.topRightCorner<3, 1>();
  s.reference_points = n;
  double squares = 0;
  for (int i = 0; i < n; ++i) {
    const double d = (s.scale * (s.rotation * from.col(i)) + s.translation - to.col(i)).norm();
    squares += d * d;
    s.reference_max_m = std::max(s.reference_max_m, d);
  }
  s.reference_rms_m = std::sqrt(squares / n);
  return s;
}

}  // namespace

ColmapImportReport ImportColmap(const ColmapImportOptions& options) {
  if (!(options.scale > 0) || !std::isfinite(options.scale)) {
    throw std::invalid_argument("--scale " + std::to_string(options.scale) + " is not a positive number");
  }
  if (options.scale != 1.0 && !options.reference.empty()) {
    throw std::invalid_argument("give --scale or --reference, not both (the reference points fix the scale)");
  }
  if (!options.depth_maps.empty() && !fs::is_directory(options.depth_maps)) {
    throw std::runtime_error(options.depth_maps.string() + ": depth map folder does not exist");
  }
  if (!fs::is_directory(options.images)) {
    throw std::runtime_error(options.images.string() + ": images folder does not exist");
  }
  ColmapImportReport report;
  const ColmapModel model = ReadColmapModel(options.model, &report.bad);
  report.binary = model.binary;
  report.cameras = static_cast<int>(model.cameras.size());
  report.images = static_cast<int>(model.images.size());

  std::vector<ImportedFrame> frames;
  std::vector<std::string> names;
  for (const ColmapImage& image : model.images) {
    ImportedFrame frame;
    frame.image = options.images / image.name;
    frame.folder = fs::path(image.name).parent_path().generic_string();
    frame.pose = geometry::PoseFromWorldToCamera(image.world_to_camera, image.translation);
    frame.camera_id = image.camera_id;
    if (!fs::is_regular_file(frame.image)) {
      report.bad.Add(data::BadItemKind::kMissingImage, image.where + ": image " + std::to_string(image.id) + ": " +
                                                           frame.image.string() + " does not exist");
      continue;
    }
    if (!options.depth_maps.empty()) {
      try {
        frame.depth_map = FindDepthMap(options.depth_maps, image.name);
      } catch (const RowError& error) {
        report.bad.Add(error);
        continue;
      }
    }
    frames.push_back(frame);
    names.push_back(image.name);
  }
  report.bad.Check("COLMAP model " + options.model.string(), options.skip_bad);

  report.similarity.scale = options.scale;
  if (!options.reference.empty()) report.similarity = FitSimilarity(options.reference, frames, names);
  const Similarity& s = report.similarity;
  for (ImportedFrame& frame : frames) {
    frame.pose = geometry::TransformWorld(frame.pose, s.scale, s.rotation, s.translation);
    frame.depth_scale = s.scale;
  }
  report.written = WriteImportedDataset(options.out, std::move(frames), model.cameras, options.split, options.skip_bad);
  return report;
}

}  // namespace kestrel::import
