#include "trainer/data/view_synthesis.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <limits>
#include <opencv2/core/eigen.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/photo.hpp>
#include <stdexcept>
#include <vector>
#include "trainer/data/image_file.h"

namespace kestrel::data {
namespace {

constexpr uint8_t kLanded = 255;
constexpr uint8_t kCrack = 128;

cv::Scalar MeanColour(const cv::Mat& image, const cv::Mat& mask = cv::Mat()) { return cv::mean(image, mask); }

// Closes one-pixel cracks (a target pixel no source pixel landed on, with landed pixels on
// both sides in a row, a column or a diagonal) from the nearest of its landed neighbours: when
// the warp magnifies, neighbouring source pixels land two pixels apart.
void CloseCracks(const std::vector<float>& depth, cv::Mat* image, cv::Mat* known) {
  const int rows = image->rows, cols = image->cols;
  const cv::Mat landed = known->clone();
  for (int y = 1; y + 1 < rows; ++y) {
    for (int x = 1; x + 1 < cols; ++x) {
      if (landed.at<uint8_t>(y, x) != 0) continue;
      const auto is_landed = [&](int dy, int dx) { return landed.at<uint8_t>(y + dy, x + dx) == kLanded; };
      const bool crack = (is_landed(0, -1) && is_landed(0, 1)) || (is_landed(-1, 0) && is_landed(1, 0)) ||
                         (is_landed(-1, -1) && is_landed(1, 1)) || (is_landed(-1, 1) && is_landed(1, -1));
      if (!crack) continue;
      int best_y = 0, best_x = 0;
      float best = std::numeric_limits<float>::infinity();
      for (int dy = -1; dy <= 1; ++dy) {
        for (int dx = -1; dx <= 1; ++dx) {
          const size_t i = size_t(y + dy) * size_t(cols) + size_t(x + dx);
          if (is_landed(dy, dx) && depth[i] < best) {
            best = depth[i];
            best_y = y + dy;
            best_x = x + dx;
          }
        }
      }
      image->at<cv::Vec3b>(y, x) = image->at<cv::Vec3b>(best_y, best_x);
      known->at<uint8_t>(y, x) = kCrack;
    }
  }
}

}  // namespace

Eigen::Matrix3d CameraMatrix(const CameraIntrinsics& camera, int width, int height) {
  const CameraIntrinsics c = ForImageSize(camera, width, height);
  Eigen::Matrix3d k;
  k << c.fx, 0, c.cx, 0, c.fy, c.cy, 0, 0, 1;
  return k;
}

WarpBorder WarpBorderFor(UnknownFill fill, const cv::Mat& image) {
  WarpBorder border{cv::BORDER_CONSTANT, cv::Scalar::all(0)};
  switch (fill) {
    case UnknownFill::kBlack:
      break;
    case UnknownFill::kBorder:
      border.mode = cv::BORDER_REPLICATE;
      break;
    case UnknownFill::kMean:
      border.value = MeanColour(image);
      break;
  }
  return border;
}

cv::Mat RotateView(const cv::Mat& image, const CameraIntrinsics& camera, const Eigen::Matrix3d& rotation,
                   UnknownFill fill) {
  const Eigen::Matrix3d k = CameraMatrix(camera, image.cols, image.rows);
  const Eigen::Matrix3d h = k * rotation * k.inverse();  // new pixel -> old pixel
  cv::Mat map;
  cv::eigen2cv(h, map);
  const WarpBorder border = WarpBorderFor(fill, image);
  cv::Mat rotated;
  cv::warpPerspective(image, rotated, map, image.size(), cv::INTER_LINEAR | cv::WARP_INVERSE_MAP, border.mode,
                      border.value);
  return rotated;
}

cv::Mat ReadDepthPng(const std::filesystem::path& file) {
  const cv::Mat raw = ReadImageFile(file, cv::IMREAD_ANYDEPTH);
  if (raw.type() != CV_16UC1) {
    throw std::runtime_error(file.string() + ": a depth image must be a 16-bit single-channel PNG (millimetres)");
  }
  cv::Mat metres(raw.size(), CV_32F);
  for (int y = 0; y < raw.rows; ++y) {
    const uint16_t* in = raw.ptr<uint16_t>(y);
    float* out = metres.ptr<float>(y);
    for (int x = 0; x < raw.cols; ++x) out[x] = (in[x] == 0 || in[x] == 65535) ? 0.0f : float(in[x]) * 0.001f;
  }
  return metres;
}

ViewWarp WarpToPose(const cv::Mat& image, const cv::Mat& depth_m, const CameraIntrinsics& camera,
                    const geometry::CameraPose& source, const geometry::CameraPose& target, UnknownFill fill) {
  if (image.type() != CV_8UC3) throw std::invalid_argument("view warp: the image must be 8-bit with 3 channels");
  if (depth_m.type() != CV_32FC1 || depth_m.size() != image.size()) {
    throw std::invalid_argument("view warp: the depth must be a float image of the colour image's size (" +
                                std::to_string(image.cols) + "x" + std::to_string(image.rows) + "), found " +
                                std::to_string(depth_m.cols) + "x" + std::to_string(depth_m.rows));
  }
  const CameraIntrinsics c = ForImageSize(camera, image.cols, image.rows);
  // X_t = A X_s + b: source camera frame -> world -> target camera frame.
  const Eigen::Matrix3d rs = source.orientation.toRotationMatrix();
  const Eigen::Matrix3d rt = target.orientation.toRotationMatrix();
  const Eigen::Matrix3f a = (rt.transpose() * rs).cast<float>();
  const Eigen::Vector3f b = (rt.transpose() * (source.position - target.position)).cast<float>();
  const float fx = float(c.fx), fy = float(c.fy), cx = float(c.cx), cy = float(c.cy);
  const int rows = image.rows, cols = image.cols;

  ViewWarp warp;
  warp.image = cv::Mat(image.size(), CV_8UC3, cv::Scalar::all(0));
  warp.known = cv::Mat(image.size(), CV_8UC1, cv::Scalar::all(0));
  std::vector<float> zbuffer(size_t(rows) * size_t(cols), std::numeric_limits<float>::infinity());
  for (int v = 0; v < rows; ++v) {
    const float* z = depth_m.ptr<float>(v);
    const cv::Vec3b* colour = image.ptr<cv::Vec3b>(v);
    const float ray_y = (float(v) - cy) / fy;
    for (int u = 0; u < cols; ++u) {
      if (!(z[u] > 0)) continue;
      const Eigen::Vector3f xs(z[u] * (float(u) - cx) / fx, z[u] * ray_y, z[u]);
      const Eigen::Vector3f xt = a * xs + b;
      if (!(xt.z() > 1e-3f)) continue;
      const float ut = fx * xt.x() / xt.z() + cx;
      const float vt = fy * xt.y() / xt.z() + cy;
      const int x = int(std::lround(ut)), y = int(std::lround(vt));
      if (x < 0 || y < 0 || x >= cols || y >= rows) continue;
      float& nearest = zbuffer[size_t(y) * size_t(cols) + size_t(x)];
      if (xt.z() >= nearest) continue;
      nearest = xt.z();
      warp.image.at<cv::Vec3b>(y, x) = colour[u];
      warp.known.at<uint8_t>(y, x) = kLanded;
    }
  }
  warp.landed = cv::countNonZero(warp.known);
  CloseCracks(zbuffer, &warp.image, &warp.known);

  const cv::Mat unknown = warp.known == 0;
  switch (fill) {
    case UnknownFill::kBlack:
      break;
    case UnknownFill::kBorder:
      if (cv::countNonZero(unknown) > 0 && warp.landed > 0) {
        cv::Mat filled;
        cv::inpaint(warp.image, unknown, filled, 1.0, cv::INPAINT_TELEA);
        warp.image = filled;
      }
      break;
    case UnknownFill::kMean:
      warp.image.setTo(MeanColour(image), unknown);
      break;
  }
  return warp;
}

}  // namespace kestrel::data
