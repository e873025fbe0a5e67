// MAVLink v2 frames for the two messages a flight controller's estimator takes an external pose
// from, written from the published message definitions (common.xml) and the serialisation rules
// of the MAVLink 2 protocol (docs/mavlink.md): fields in wire order (sorted by type size, largest
// first, extension fields after in declaration order), little-endian, trailing zero bytes of the
// payload truncated, CRC-16/MCRF4XX over the frame after its start byte plus the message's
// CRC_EXTRA. No heap, no exceptions, no dependency beyond the C++ standard headers.
#ifndef KESTREL_MAVLINK_MAVLINK_H_
#define KESTREL_MAVLINK_MAVLINK_H_

#include <cstddef>
#include <cstdint>

namespace kestrel::mavlink {

constexpr uint8_t kMagicV2 = 0xFD;
constexpr size_t kHeaderBytes = 10;   // magic, len, incompat, compat, seq, sysid, compid, msgid (3)
constexpr size_t kChecksumBytes = 2;  // no signature
constexpr size_t kMaxFrameBytes = kHeaderBytes + 255 + kChecksumBytes;

constexpr uint32_t kOdometryId = 331;
constexpr uint8_t kOdometryCrcExtra = 91;
constexpr size_t kOdometryPayloadBytes = 233;
constexpr uint32_t kVisionPositionEstimateId = 102;
constexpr uint8_t kVisionPositionEstimateCrcExtra = 158;
constexpr size_t kVisionPositionEstimatePayloadBytes = 117;

// MAV_FRAME and MAV_ESTIMATOR_TYPE values these messages use.
constexpr uint8_t kMavFrameLocalNed = 1;
constexpr uint8_t kMavFrameBodyFrd = 12;
constexpr uint8_t kMavFrameLocalFrd = 20;
constexpr uint8_t kMavEstimatorTypeVision = 2;
// MAV_COMP_ID_VISUAL_INERTIAL_ODOMETRY: the default component id of the sender.
constexpr uint8_t kMavCompIdVisualInertialOdometry = 197;

// ODOMETRY (#331), fields as common.xml names them; NaN in the first element of a covariance
// marks it unknown.
struct Odometry {
  uint64_t time_usec = 0;
  uint8_t frame_id = kMavFrameLocalNed;
  uint8_t child_frame_id = kMavFrameBodyFrd;
  float x = 0, y = 0, z = 0;
  float q[4] = {1, 0, 0, 0};  // w, x, y, z: body to frame_id
  float vx = 0, vy = 0, vz = 0;
  float rollspeed = 0, pitchspeed = 0, yawspeed = 0;
  float pose_covariance[21] = {};      // upper triangle of the 6x6 (x, y, z, roll, pitch, yaw), row-major
  float velocity_covariance[21] = {};  // likewise for (vx, vy, vz, rollspeed, pitchspeed, yawspeed)
  uint8_t reset_counter = 0;
  uint8_t estimator_type = kMavEstimatorTypeVision;
  int8_t quality = 0;  // 0: unknown, 1..100 worst to best, -1 failed
};

// VISION_POSITION_ESTIMATE (#102).
struct VisionPositionEstimate {
  uint64_t usec = 0;
  float x = 0, y = 0, z = 0;
  float roll = 0, pitch = 0, yaw = 0;  // rad
  float covariance[21] = {};           // as Odometry::pose_covariance
  uint8_t reset_counter = 0;
};

// CRC-16/MCRF4XX (the X.25 CRC MAVLink uses): `crc` updated with `size` bytes.
uint16_t Crc16Accumulate(const uint8_t* data, size_t size, uint16_t crc);
constexpr uint16_t kCrc16Init = 0xFFFF;

// Frames messages from one system and component with a running sequence number.
class Encoder {
 public:
  Encoder(uint8_t system_id, uint8_t component_id) : system_id_(system_id), component_id_(component_id) {}

  // Writes one frame into `out` and returns its length, or 0 when `capacity` is below
  // kMaxFrameBytes (nothing written then).
  size_t Encode(const Odometry& message, uint8_t* out, size_t capacity);
  size_t Encode(const VisionPositionEstimate& message, uint8_t* out, size_t capacity);

  uint8_t next_sequence() const { return sequence_; }

 private:
  size_t Frame(uint32_t message_id, uint8_t crc_extra, const uint8_t* payload, size_t payload_bytes, uint8_t* out,
               size_t capacity);

  uint8_t system_id_;
  uint8_t component_id_;
  uint8_t sequence_ = 0;
};

}  // namespace kestrel::mavlink

#endif  // KESTREL_MAVLINK_MAVLINK_H_
