// kestrel-fw-sim --mavlink udp:IPV4:PORT: one MAVLink v2 message per valid pose, over UDP, with
// the frame conversions of a setup file (docs/mavlink.md). The socket is opened and the setup
// read before the simulation starts; sending a frame allocates nothing.
#ifndef KESTREL_FIRMWARE_SIM_MAVLINK_SENDER_H_
#define KESTREL_FIRMWARE_SIM_MAVLINK_SENDER_H_

#include <cstdint>

#include "kestrel/mavlink/frames.h"
#include "kestrel/mavlink/mavlink.h"
#include "kestrel/session.h"
#include "kestrel/status.h"

namespace kestrel::fwsim {

enum class MavlinkMessage : uint8_t { kOdometry, kVisionPositionEstimate };

// Reads a frame setup file: lines "world_to_ned R00 R01 ... R22", "world_origin_ned X Y Z",
// "camera_to_body R00 ... R22", "camera_in_body X Y Z", or three or more
// "point WX WY WZ NX NY NZ" (surveyed world -> NED pairs that world_to_ned and world_origin_ned are
// fitted to); '#' starts a comment. Errors name the file and line.
Status ReadFrameSetup(const char* path, mavlink::FrameSetup* setup, double* fit_rms_m);

class MavlinkSender {
 public:
  MavlinkSender() = default;
  ~MavlinkSender();
  MavlinkSender(const MavlinkSender&) = delete;
  MavlinkSender& operator=(const MavlinkSender&) = delete;

  // `target` is "udp:A.B.C.D:PORT".
  Status Open(const char* target, MavlinkMessage message, const mavlink::FrameSetup& setup);
  // One message for `pose`; a failed send is counted, not fatal.
  void Send(const Pose& pose);
  static void SendCallback(void* sender, const Pose& pose) { static_cast<MavlinkSender*>(sender)->Send(pose); }

  int64_t sent() const { return sent_; }
  int64_t send_errors() const { return send_errors_; }

 private:
  int socket_ = -1;
  uint8_t address_[16] = {};  // a sockaddr_in
  MavlinkMessage message_ = MavlinkMessage::kOdometry;
  mavlink::FrameSetup setup_;
  mavlink::Encoder encoder_{1, mavlink::kMavCompIdVisualInertialOdometry};
  int64_t sent_ = 0;
  int64_t send_errors_ = 0;
};

}  // namespace kestrel::fwsim

#endif  // KESTREL_FIRMWARE_SIM_MAVLINK_SENDER_H_
