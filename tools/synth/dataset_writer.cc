#include "tools/synth/dataset_writer.h"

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

void DatasetWriter::AddFrame(const cv::Mat& image, const geometry::CameraPose& pose) {
  if (sequence_ == 0) throw std::logic_error("DatasetWriter::AddFrame before BeginSequence");
  const std::string image_path = ImagePath(sequence_, frame_);
  const std::filesystem::path full = root_ / image_path;
  if (!cv::imwrite(full.string(), image)) throw std::runtime_error(full.string() + ": cannot write the image");
  bytes_ += static_cast<int64_t>(std::filesystem::file_size(full));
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
