#include "tools/synth/dataset_writer.h"

#include <cmath>
#include <cstdio>
#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <stdexcept>

namespace kestrel::synth {
namespace {

template <typename... Values>
std::string Format(const char* format, Values... values) {
  char buffer[256];
  std::snprintf(buffer, sizeof(buffer), format, values...);
  return buffer;
}

}  // namespace

bool ParseDatasetFormat(const std::string& name, DatasetFormat* format) {
  for (const DatasetFormat f : {DatasetFormat::kCambridge, DatasetFormat::kSevenScenes}) {
    if (name == DatasetFormatName(f)) {
      *format = f;
      return true;
    }
  }
  return false;
}

std::string DatasetFormatName(DatasetFormat format) {
  return format == DatasetFormat::kCambridge ? "cambridge" : "7scenes";
}

std::string DepthPath(const std::string& image_path) {
  for (const std::string suffix : {".color.png", ".png"}) {
    if (image_path.size() > suffix.size() &&
        image_path.compare(image_path.size() - suffix.size(), suffix.size(), suffix) == 0) {
      return image_path.substr(0, image_path.size() - suffix.size()) + ".depth.png";
    }
  }
  throw std::invalid_argument(image_path + ": not a .png image, no depth path");
}

cv::Mat DepthMillimetres(const cv::Mat& depth_m) {
  if (depth_m.type() != CV_32F) throw std::invalid_argument("depth: CV_32F metres expected");
  cv::Mat mm(depth_m.size(), CV_16U);
  for (int y = 0; y < depth_m.rows; ++y) {
    const float* in = depth_m.ptr<float>(y);
    auto* out = mm.ptr<uint16_t>(y);
    for (int x = 0; x < depth_m.cols; ++x) {
      const double rounded = std::round(1000.0 * in[x]);
      out[x] = rounded >= 1.0 && rounded <= 65535.0 ? static_cast<uint16_t>(rounded) : 0;  // NaN fails both
    }
  }
  return mm;
}

DatasetWriter::DatasetWriter(DatasetFormat format, std::filesystem::path root, const PinholeCamera& camera)
    : format_(format), root_(std::move(root)), camera_(camera) {
  std::filesystem::create_directories(root_);
}

std::string DatasetWriter::ImagePath(int sequence, int frame) const {
  if (format_ == DatasetFormat::kCambridge) return Format("seq%d/frame%05d.png", sequence, frame + 1);
  return Format("seq-%02d/frame-%06d.color.png", sequence, frame);
}

void DatasetWriter::BeginSequence(bool train) {
  ++sequence_;
  frame_ = 0;
  train_ = train;
  (train ? train_sequences_ : test_sequences_).push_back(sequence_);
  std::filesystem::create_directories(root_ / std::filesystem::path(ImagePath(sequence_, 0)).parent_path());
}

void DatasetWriter::WriteImage(const std::string& relative, const cv::Mat& image) {
  const std::filesystem::path full = root_ / relative;
  if (!cv::imwrite(full.string(), image)) throw std::runtime_error(full.string() + ": cannot write the image");
  bytes_ += static_cast<int64_t>(std::filesystem::file_size(full));
}

void DatasetWriter::AddFrame(const cv::Mat& image, const geometry::CameraPose& pose, const cv::Mat* depth_m) {
  if (sequence_ == 0) throw std::logic_error("DatasetWriter::AddFrame before BeginSequence");
  const std::string image_path = ImagePath(sequence_, frame_);
  WriteImage(image_path, image);
  if (depth_m != nullptr) WriteImage(DepthPath(image_path), DepthMillimetres(*depth_m));
  if (format_ == DatasetFormat::kCambridge) {
    const Eigen::Vector3d& c = pose.position;
    const Eigen::Quaterniond q = geometry::CambridgeQuaternion(pose);
    (train_ ? train_labels_ : test_labels_) +=
        image_path + Format(" %.6f %.6f %.6f %.9f %.9f %.9f %.9f\n", c.x(), c.y(), c.z(), q.w(), q.x(), q.y(), q.z());
  } else {
    const Eigen::Matrix4d t = geometry::CameraToWorld(pose);
    std::string text;
    for (int r = 0; r < 4; ++r) {
      text += Format("%.12e %.12e %.12e %.12e\n", t(r, 0), t(r, 1), t(r, 2), t(r, 3));
    }
    WriteText(Format("seq-%02d/frame-%06d.pose.txt", sequence_, frame_), text);
  }
  ++frame_;
}

void DatasetWriter::Finish() {
  if (format_ == DatasetFormat::kCambridge) {
    const std::string header = "Visual Landmark Dataset V1\nImageFile, Camera Position [X Y Z W P Q R]\n\n";
    WriteText("dataset_train.txt", header + train_labels_);
    WriteText("dataset_test.txt", header + test_labels_);
  } else {
    std::string train, test;
    for (int s : train_sequences_) train += Format("sequence%d\n", s);
    for (int s : test_sequences_) test += Format("sequence%d\n", s);
    WriteText("TrainSplit.txt", train);
    WriteText("TestSplit.txt", test);
  }
  WriteText("camera-intrinsics.txt", Format("%.12e %.12e %.12e\n%.12e %.12e %.12e\n%.12e %.12e %.12e\n", camera_.fx,
                                            0.0, camera_.cx, 0.0, camera_.fy, camera_.cy, 0.0, 0.0, 1.0));
}

void DatasetWriter::WriteText(const std::string& relative, const std::string& text) {
  const std::filesystem::path full = root_ / relative;
  std::ofstream out(full, std::ios::binary);
  out << text;
  out.close();
  if (!out) throw std::runtime_error(full.string() + ": cannot write");
  bytes_ += static_cast<int64_t>(text.size());
}

}  // namespace kestrel::synth
