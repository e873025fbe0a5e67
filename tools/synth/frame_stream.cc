#include "tools/synth/frame_stream.h"

#include <cstring>
#include <iterator>
#include <opencv2/imgproc.hpp>
#include <stdexcept>
#include <string>
#include <vector>

#include "schema/frame_stream_format.h"

namespace kestrel::synth {
namespace {

// Little-endian encoders: the stream has the same bytes on any host.
void PutU32(std::vector<uint8_t>* out, uint32_t v) {
  for (int i = 0; i < 4; ++i) out->push_back(static_cast<uint8_t>(v >> (8 * i)));
}
void PutU64(std::vector<uint8_t>* out, uint64_t v) {
  for (int i = 0; i < 8; ++i) out->push_back(static_cast<uint8_t>(v >> (8 * i)));
}
void PutF64(std::vector<uint8_t>* out, double v) {
  uint64_t bits;
  std::memcpy(&bits, &v, sizeof(bits));
  PutU64(out, bits);
}

}  // namespace

FrameStreamWriter::FrameStreamWriter(const std::filesystem::path& path, const PinholeCamera& camera, PixelFormat format,
                                     int row_alignment, double frame_rate)
    : path_(path), camera_(camera), format_(format) {
  if (IsYuv(format)) {
    throw std::invalid_argument(std::string("frame stream: the writer makes RGB888, BGR888 or GRAY8 streams, not ") +
                                FormatName(format));
  }
  if (row_alignment < 1 || row_alignment > 4096) {
    throw std::invalid_argument("frame stream: row alignment " + std::to_string(row_alignment) + " (1 to 4096)");
  }
  const uint32_t row = static_cast<uint32_t>(camera.width * BytesPerPixel(format));
  const auto align = static_cast<uint32_t>(row_alignment);
  stride_ = (row + align - 1) / align * align;
  if (path.has_parent_path()) std::filesystem::create_directories(path.parent_path());
  out_.open(path, std::ios::binary | std::ios::trunc);
  if (!out_) throw std::runtime_error(path.string() + ": cannot create the frame stream");
  std::vector<uint8_t> header(std::begin(frame_stream::kMagic), std::end(frame_stream::kMagic));
  PutU32(&header, frame_stream::kVersion);
  PutU32(&header, frame_stream::kHeaderBytes);
  PutU32(&header, static_cast<uint32_t>(camera.width));
  PutU32(&header, static_cast<uint32_t>(camera.height));
  PutU32(&header, static_cast<uint32_t>(format));
  PutU32(&header, stride_);
  PutU32(&header, 0);  // frame count, written by Finish
  PutU32(&header, frame_stream::kRecordHeaderBytes);
  PutF64(&header, frame_rate);
  for (const double k : {camera.fx, camera.fy, camera.cx, camera.cy}) PutF64(&header, k);
  header.resize(frame_stream::kHeaderBytes, 0);  // reserved
  out_.write(reinterpret_cast<const char*>(header.data()), static_cast<std::streamsize>(header.size()));
}

void FrameStreamWriter::Add(const cv::Mat& bgr, uint64_t timestamp_us, const geometry::CameraPose* pose) {
  if (bgr.type() != CV_8UC3 || bgr.cols != camera_.width || bgr.rows != camera_.height) {
    throw std::invalid_argument("frame stream: frame is not 8-bit BGR of " + std::to_string(camera_.width) + "x" +
                                std::to_string(camera_.height));
  }
  cv::Mat pixels;
  switch (format_) {
    case PixelFormat::kRgb888:
      cv::cvtColor(bgr, pixels, cv::COLOR_BGR2RGB);
      break;
    case PixelFormat::kBgr888:
      pixels = bgr;
      break;
    case PixelFormat::kGray8:
      cv::cvtColor(bgr, pixels, cv::COLOR_BGR2GRAY);
      break;
    case PixelFormat::kNv12:
    case PixelFormat::kNv21:
    case PixelFormat::kI420:
    case PixelFormat::kYuyv:
    case PixelFormat::kUyvy:
      throw std::logic_error("frame stream: YUV streams are not written (the constructor refuses them)");
  }
  std::vector<uint8_t> record;
  record.reserve(frame_stream::kRecordHeaderBytes + static_cast<size_t>(stride_) * camera_.height);
  PutU64(&record, timestamp_us);
  PutU32(&record, pose != nullptr ? frame_stream::kFlagPose : 0u);
  PutU32(&record, stride_ * static_cast<uint32_t>(camera_.height));
  const geometry::CameraPose truth = pose != nullptr ? *pose : geometry::CameraPose{};
  const Eigen::Quaterniond q = geometry::CanonicalQuaternion(truth.orientation);
  for (const double v : {truth.position.x(), truth.position.y(), truth.position.z()}) PutF64(&record, pose ? v : 0.0);
  for (const double v : {q.w(), q.x(), q.y(), q.z()}) PutF64(&record, pose ? v : 0.0);
  const size_t row_bytes = static_cast<size_t>(pixels.cols) * pixels.elemSize();
  for (int r = 0; r < pixels.rows; ++r) {
    const uint8_t* row = pixels.ptr<uint8_t>(r);
    record.insert(record.end(), row, row + row_bytes);
    record.resize(record.size() + (stride_ - row_bytes), 0);
  }
  out_.write(reinterpret_cast<const char*>(record.data()), static_cast<std::streamsize>(record.size()));
  if (!out_) throw std::runtime_error(path_.string() + ": write failed at frame " + std::to_string(frames_));
  ++frames_;
}

void FrameStreamWriter::Finish() {
  std::vector<uint8_t> count;
  PutU32(&count, static_cast<uint32_t>(frames_));
  out_.seekp(frame_stream::header_field::kFrameCount);
  out_.write(reinterpret_cast<const char*>(count.data()), 4);
  out_.close();
  if (!out_) throw std::runtime_error(path_.string() + ": cannot finish the frame stream");
}

int64_t FrameStreamWriter::bytes() const {
  return frame_stream::kHeaderBytes + static_cast<int64_t>(frames_) * (frame_stream::kRecordHeaderBytes +
                                                                       static_cast<int64_t>(stride_) * camera_.height);
}

}  // namespace kestrel::synth
