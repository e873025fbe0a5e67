#include "kestrel/mavlink/mavlink.h"

#include <cstring>

namespace kestrel::mavlink {
namespace {

// Little-endian field writer over a payload buffer.
class Writer {
 public:
  explicit Writer(uint8_t* out) : out_(out) {}
  void U8(uint8_t v) { out_[size_++] = v; }
  void U64(uint64_t v) {
    for (int i = 0; i < 8; ++i) U8(uint8_t(v >> (8 * i)));
  }
  void F32(float v) {
    uint32_t bits;
    std::memcpy(&bits, &v, sizeof(bits));
    for (int i = 0; i < 4; ++i) U8(uint8_t(bits >> (8 * i)));
  }
  void F32s(const float* v, int n) {
    for (int i = 0; i < n; ++i) F32(v[i]);
  }
  size_t size() const { return size_; }

 private:
  uint8_t* out_;
  size_t size_ = 0;
};

}  // namespace

uint16_t Crc16Accumulate(const uint8_t* data, size_t size, uint16_t crc) {
  for (size_t i = 0; i < size; ++i) {
    uint8_t t = uint8_t(data[i] ^ uint8_t(crc & 0xFF));
    t = uint8_t(t ^ (t << 4));
    crc = uint16_t((crc >> 8) ^ (uint16_t(t) << 8) ^ (uint16_t(t) << 3) ^ (t >> 4));
  }
  return crc;
}

size_t Encoder::Frame(uint32_t message_id, uint8_t crc_extra, const uint8_t* payload, size_t payload_bytes,
                      uint8_t* out, size_t capacity) {
  if (out == nullptr || capacity < kMaxFrameBytes) return 0;
  // MAVLink 2 truncates the payload's trailing zero bytes (at least one byte stays).
  while (payload_bytes > 1 && payload[payload_bytes - 1] == 0) --payload_bytes;
  out[0] = kMagicV2;
  out[1] = uint8_t(payload_bytes);
  out[2] = 0;  // incompat_flags: not signed
  out[3] = 0;  // compat_flags
  out[4] = sequence_++;
  out[5] = system_id_;
  out[6] = component_id_;
  out[7] = uint8_t(message_id);
  out[8] = uint8_t(message_id >> 8);
  out[9] = uint8_t(message_id >> 16);
  std::memcpy(out + kHeaderBytes, payload, payload_bytes);
  uint16_t crc = Crc16Accumulate(out + 1, kHeaderBytes - 1 + payload_bytes, kCrc16Init);
  crc = Crc16Accumulate(&crc_extra, 1, crc);
  out[kHeaderBytes + payload_bytes] = uint8_t(crc);
  out[kHeaderBytes + payload_bytes + 1] = uint8_t(crc >> 8);
  return kHeaderBytes + payload_bytes + kChecksumBytes;
}

size_t Encoder::Encode(const Odometry& m, uint8_t* out, size_t capacity) {
  uint8_t payload[kOdometryPayloadBytes];
  Writer w(payload);
  w.U64(m.time_usec);
  w.F32(m.x);
  w.F32(m.y);
  w.F32(m.z);
  w.F32s(m.q, 4);
  w.F32(m.vx);
  w.F32(m.vy);
  w.F32(m.vz);
  w.F32(m.rollspeed);
  w.F32(m.pitchspeed);
  w.F32(m.yawspeed);
  w.F32s(m.pose_covariance, 21);
  w.F32s(m.velocity_covariance, 21);
  w.U8(m.frame_id);
  w.U8(m.child_frame_id);
  // Extensions, in declaration order.
  w.U8(m.reset_counter);
  w.U8(m.estimator_type);
  w.U8(uint8_t(m.quality));
  return Frame(kOdometryId, kOdometryCrcExtra, payload, w.size(), out, capacity);
}

size_t Encoder::Encode(const VisionPositionEstimate& m, uint8_t* out, size_t capacity) {
  uint8_t payload[kVisionPositionEstimatePayloadBytes];
  Writer w(payload);
  w.U64(m.usec);
  w.F32(m.x);
  w.F32(m.y);
  w.F32(m.z);
  w.F32(m.roll);
  w.F32(m.pitch);
  w.F32(m.yaw);
  // Extensions.
  w.F32s(m.covariance, 21);
  w.U8(m.reset_counter);
  return Frame(kVisionPositionEstimateId, kVisionPositionEstimateCrcExtra, payload, w.size(), out, capacity);
}

}  // namespace kestrel::mavlink
