#include "trainer/data/camera_frames.h"

#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <random>
#include <stdexcept>

#include "trainer/data/image_file.h"

namespace kestrel::data {
namespace {

std::vector<std::string> ImageFiles(const std::filesystem::path& dir) {
  std::vector<std::string> files;
  std::error_code error;
  for (const auto& entry : std::filesystem::directory_iterator(dir, error)) {
    const std::string ext = entry.path().extension().string();
    if (entry.is_regular_file() && (ext == ".jpg" || ext == ".png" || ext == ".jpeg")) {
      files.push_back(entry.path().string());
    }
  }
  std::sort(files.begin(), files.end());
  return files;
}

std::vector<cv::Mat> ReadImages(const std::vector<std::string>& files, int count) {
  std::vector<cv::Mat> images;
  for (const std::string& file : files) {
    if (static_cast<int>(images.size()) >= count) break;
    images.push_back(data::ReadImageFile(file, cv::IMREAD_COLOR));  // its size bounded, a JPEG checked
  }
  return images;
}

std::vector<cv::Mat> SyntheticFrames(int count) {
  std::mt19937 rng(7);
  std::vector<cv::Mat> frames;
  for (int k = 0; k < count; ++k) {
    cv::Mat frame(480, 640, CV_8UC3);
    for (int y = 0; y < frame.rows; ++y) {
      for (int x = 0; x < frame.cols; ++x) {
        frame.at<cv::Vec3b>(y, x) =
            cv::Vec3b(static_cast<uint8_t>((x / 3 + k * 2) % 256), static_cast<uint8_t>((y / 2 + x / 5) % 256),
                      static_cast<uint8_t>(255 - (y / 2) % 256));
      }
    }
    const cv::Rect square(40 + 8 * k % 400, 60 + 5 * k % 300, 120, 120);
    cv::Mat checker(square.size(), CV_8UC3);
    for (int y = 0; y < checker.rows; ++y)
      for (int x = 0; x < checker.cols; ++x)
        checker.at<cv::Vec3b>(y, x) = cv::Vec3b::all((x / 12 + y / 12) % 2 ? 230 : 25);
    checker.copyTo(frame(square));
    cv::Mat noise(frame.size(), CV_16SC3);
    cv::randn(noise, 0, 6);
    frame.convertTo(frame, CV_16SC3);
    frame += noise;
    frame.convertTo(frame, CV_8UC3);  // saturating
    frames.push_back(frame);
  }
  return frames;
}

std::string SharedDataDir() {
  if (const char* env = std::getenv("KESTREL_SHARED_DATA"); env != nullptr && *env != '\0') return env;
  return KESTREL_SHARED_DATA_DIR;
}

}  // namespace

CameraFrames LoadCameraFrames(const std::string& dir, int count) {
  CameraFrames frames;
  if (!dir.empty()) {
    frames.images = ReadImages(ImageFiles(dir), count);
    if (frames.images.empty()) throw std::runtime_error("no readable .jpg/.png image in '" + dir + "'");
    frames.description = std::to_string(frames.images.size()) + " frames from " + dir;
    return frames;
  }
  const std::filesystem::path shared = std::filesystem::path(SharedDataDir()) / "7scenes-redkitchen" / "seq-02";
  frames.images = ReadImages(ImageFiles(shared), count);
  if (!frames.images.empty()) {
    frames.description = std::to_string(frames.images.size()) + " real " + std::to_string(frames.images[0].cols) + "x" +
                         std::to_string(frames.images[0].rows) + " 7-Scenes frames from " + shared.string();
    return frames;
  }
  frames.images = SyntheticFrames(count);
  frames.description = std::to_string(count) + " synthetic 640x480 frames (" + shared.string() + " not found)";
  return frames;
}

}  // namespace kestrel::data
