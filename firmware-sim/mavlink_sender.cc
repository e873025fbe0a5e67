#include "firmware-sim/mavlink_sender.h"

#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <cstring>

namespace kestrel::fwsim {
namespace {

constexpr int kMaxPoints = 64;

// Reads `count` numbers after the keyword into `out`; false when there are fewer or more.
bool Numbers(const char* text, int count, double* out) {
  for (int i = 0; i < count; ++i) {
    char* end = nullptr;
    out[i] = std::strtod(text, &end);
    if (end == text) return false;
    text = end;
  }
  while (*text == ' ' || *text == '\t' || *text == '\r' || *text == '\n') ++text;
  return *text == '\0';
}

}  // namespace

Status ReadFrameSetup(const char* path, mavlink::FrameSetup* setup, double* fit_rms_m) {
  FILE* file = std::fopen(path, "r");
  if (file == nullptr) {
    return Status::Error(StatusCode::kInvalidArgument, "%s: cannot open: %s", path, std::strerror(errno));
  }
  static double world[kMaxPoints][3], ned[kMaxPoints][3];
  int points = 0;
  bool rotation_given = false;
  char line[512];
  int number = 0;
  Status status = Status::Ok();
  while (status.ok() && std::fgets(line, sizeof(line), file) != nullptr) {
    ++number;
    char* hash = std::strchr(line, '#');
    if (hash != nullptr) *hash = '\0';
    char keyword[32] = "";
    int consumed = 0;
    if (std::sscanf(line, " %31s %n", keyword, &consumed) != 1) continue;  // blank
    const char* rest = line + consumed;
    double v[9];
    bool ok = false;
    if (std::strcmp(keyword, "world_to_ned") == 0 && (ok = Numbers(rest, 9, v))) {
      for (int i = 0; i < 9; ++i) setup->world_to_ned[i / 3][i % 3] = v[i];
      rotation_given = true;
    } else if (std::strcmp(keyword, "world_origin_ned") == 0 && (ok = Numbers(rest, 3, v))) {
      for (int i = 0; i < 3; ++i) setup->world_origin_ned[i] = v[i];
    } else if (std::strcmp(keyword, "camera_to_body") == 0 && (ok = Numbers(rest, 9, v))) {
      for (int i = 0; i < 9; ++i) setup->camera_to_body[i / 3][i % 3] = v[i];
    } else if (std::strcmp(keyword, "camera_in_body") == 0 && (ok = Numbers(rest, 3, v))) {
      for (int i = 0; i < 3; ++i) setup->camera_in_body[i] = v[i];
    } else if (std::strcmp(keyword, "point") == 0 && (ok = Numbers(rest, 6, v))) {
      if (points == kMaxPoints) {
        status = Status::Error(StatusCode::kInvalidArgument, "%s:%d: more than %d points", path, number, kMaxPoints);
      } else {
        for (int i = 0; i < 3; ++i) world[points][i] = v[i], ned[points][i] = v[3 + i];
        ++points;
      }
    }
    if (!ok && status.ok()) {
      status = Status::Error(StatusCode::kInvalidArgument,
                             "%s:%d: '%s' expected world_to_ned (9 numbers), world_origin_ned (3), camera_to_body "
                             "(9), camera_in_body (3) or point (6)",
                             path, number, keyword);
    }
  }
  std::fclose(file);
  KESTREL_RETURN_IF_ERROR(status);
  if (fit_rms_m != nullptr) *fit_rms_m = 0;
  if (points > 0) {
    if (rotation_given) {
      return Status::Error(StatusCode::kInvalidArgument, "%s: give world_to_ned or points, not both", path);
    }
    if (!mavlink::FitWorldToNed(world, ned, points, setup, fit_rms_m)) {
      return Status::Error(StatusCode::kInvalidArgument,
                           "%s: %d points do not fix a rotation (at least 3, not all on one line)", path, points);
    }
  }
  const char* bad = nullptr;
  if (!mavlink::SetupIsValid(*setup, &bad)) {
    return Status::Error(StatusCode::kInvalidArgument, "%s: %s is not a rotation (orthonormal, determinant +1)", path,
                         bad);
  }
  return Status::Ok();
}

MavlinkSender::~MavlinkSender() {
  if (socket_ >= 0) close(socket_);
}

Status MavlinkSender::Open(const char* target, MavlinkMessage message, const mavlink::FrameSetup& setup) {
  char host[64];
  unsigned port = 0;
  char tail = 0;
  if (std::strncmp(target, "udp:", 4) != 0 || std::sscanf(target + 4, "%63[0-9.]:%u%c", host, &port, &tail) != 2 ||
      port < 1 || port > 65535) {
    return Status::Error(StatusCode::kInvalidArgument, "--mavlink: '%s', expected udp:A.B.C.D:PORT", target);
  }
  sockaddr_in address{};
  address.sin_family = AF_INET;
  address.sin_port = htons(uint16_t(port));
  if (inet_pton(AF_INET, host, &address.sin_addr) != 1) {
    return Status::Error(StatusCode::kInvalidArgument, "--mavlink: '%s' is not an IPv4 address", host);
  }
  static_assert(sizeof(address) <= sizeof(address_), "address buffer");
  std::memcpy(address_, &address, sizeof(address));
  socket_ = socket(AF_INET, SOCK_DGRAM, 0);
  if (socket_ < 0) {
    return Status::Error(StatusCode::kInternal, "--mavlink: cannot create a UDP socket: %s", std::strerror(errno));
  }
  message_ = message;
  setup_ = setup;
  return Status::Ok();
}

void MavlinkSender::Send(const Pose& pose) {
  uint8_t frame[mavlink::kMaxFrameBytes];
  const mavlink::BodyPose body = mavlink::ToBody(pose, setup_);
  size_t size = 0;
  switch (message_) {
    case MavlinkMessage::kOdometry:
      size = encoder_.Encode(mavlink::ToOdometry(body), frame, sizeof(frame));
      break;
    case MavlinkMessage::kVisionPositionEstimate:
      size = encoder_.Encode(mavlink::ToVisionPositionEstimate(body), frame, sizeof(frame));
      break;
  }
  const ssize_t n = sendto(socket_, frame, size, 0, reinterpret_cast<const sockaddr*>(address_), sizeof(sockaddr_in));
  if (n == ssize_t(size)) {
    ++sent_;
  } else {
    ++send_errors_;
  }
}

}  // namespace kestrel::fwsim
