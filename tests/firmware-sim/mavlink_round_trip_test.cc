// kestrel-fw-sim --mavlink against an independent MAVLink implementation: node-mavlink (npm,
// tests/mavlink/receive.js) receives the UDP datagrams on loopback and decodes them with its own
// framing, CRC and field tables; every field is checked against fw-sim's CSV poses put through the
// frame conversions as computed here (quaternion algebra, not the library's matrices). Skipped
// with a message when node or node-mavlink is missing (install: cd tests/mavlink && npm ci).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "fw_sim_test_support.h"
#include "trainer/model_file/model_builder.h"

namespace kestrel::fwsim::testing {
namespace {

using Quaternion = std::array<double, 4>;  // w, x, y, z
using Vector = std::array<double, 3>;

Quaternion AxisAngle(double x, double y, double z, double angle) {
  const double n = std::sqrt(x * x + y * y + z * z), s = std::sin(angle / 2) / n;
  return {std::cos(angle / 2), x * s, y * s, z * s};
}
Quaternion Multiply(const Quaternion& a, const Quaternion& b) {
  return {a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3], a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2],
          a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1], a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0]};
}
Quaternion Conjugate(const Quaternion& q) { return {q[0], -q[1], -q[2], -q[3]}; }
Vector Rotate(const Quaternion& q, const Vector& v) {
  const Quaternion r = Multiply(Multiply(q, {0, v[0], v[1], v[2]}), Conjugate(q));
  return {r[1], r[2], r[3]};
}
// Row-major matrix of q, as the setup file wants it.
std::string MatrixText(const Quaternion& q) {
  std::string text;
  for (int row = 0; row < 3; ++row) {
    for (int col = 0; col < 3; ++col) {
      Vector e{0, 0, 0};
      e[col] = 1;
      char number[32];
      std::snprintf(number, sizeof(number), " %.17g", Rotate(q, e)[row]);
      text += number;
    }
  }
  return text;
}

// The setup of the test: a world rotated 40 deg about a tilted axis and offset; a camera pitched
// down 20 deg from looking forward, 12 cm ahead of and 5 cm below the body origin.
const Quaternion kWorldToNed = AxisAngle(0.2, -0.3, 1, 0.7);
const Vector kWorldOriginNed = {12.5, -3.25, -1.5};
// Optical (x right, y down, z forward) -> FRD for a forward camera, then pitched down about body y.
const Quaternion kCameraToBody =
    Multiply(AxisAngle(0, 1, 0, -0.35), Multiply(AxisAngle(1, 1, 1, 2 * M_PI / 3), Quaternion{1, 0, 0, 0}));
const Vector kCameraInBody = {0.12, 0, 0.05};
const float kPositionVariance[3] = {0.04f, 0.09f, 0.25f};
const float kOrientationVariance[3] = {0.0004f, 0.0009f, 0.0016f};

bool HaveNodeMavlink() {
  return std::system("node --version > /dev/null 2>&1") == 0 &&
         std::filesystem::exists(std::string(KESTREL_MAVLINK_PEER_DIR) + "/node_modules/node-mavlink");
}

double Number(const nlohmann::json& v) {
  return v.is_string() && v.get<std::string>() == "NaN" ? std::nan("") : v.get<double>();
}

void ExpectNear(double got, double want, double tolerance, const std::string& what) {
  if (std::isnan(want)) {
    EXPECT_TRUE(std::isnan(got)) << what;
  } else {
    EXPECT_NEAR(got, want, tolerance) << what;
  }
}

struct Expected {
  uint64_t time_usec;
  Vector position;
  Quaternion q;
  double roll, pitch, yaw;
  double covariance[21];
  int reset_counter;
};

// What the conversions should give for one CSV row.
Expected ExpectedOf(const std::map<std::string, std::string>& row, int reset_counter) {
  Expected e;
  e.time_usec = std::stoull(row.at("timestamp_us"));
  e.reset_counter = reset_counter;
  const float p[3] = {float(std::stoi(row.at("raw_x"))) / float(1 << 16),
                      float(std::stoi(row.at("raw_y"))) / float(1 << 16),
                      float(std::stoi(row.at("raw_z"))) / float(1 << 16)};
  Quaternion q_wc;
  const char* names[4] = {"raw_qw", "raw_qx", "raw_qy", "raw_qz"};
  for (int i = 0; i < 4; ++i) q_wc[i] = float(std::stoi(row.at(names[i]))) / float(1 << 30);
  const double n = std::sqrt(q_wc[0] * q_wc[0] + q_wc[1] * q_wc[1] + q_wc[2] * q_wc[2] + q_wc[3] * q_wc[3]);
  for (double& c : q_wc) c /= n;
  Quaternion q_nb = Multiply(Multiply(kWorldToNed, q_wc), Conjugate(kCameraToBody));
  if (q_nb[0] < 0) {
    for (double& c : q_nb) c = -c;
  }
  e.q = q_nb;
  const Vector camera = Rotate(kWorldToNed, {p[0], p[1], p[2]});
  const Vector lever = Rotate(q_nb, kCameraInBody);
  for (int i = 0; i < 3; ++i) e.position[i] = camera[i] + kWorldOriginNed[i] - lever[i];
  const double w = q_nb[0], x = q_nb[1], y = q_nb[2], z = q_nb[3];
  e.roll = std::atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y));
  e.pitch = std::asin(2 * (w * y - z * x));
  e.yaw = std::atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z));
  // Covariance: R diag R^T per block, R's columns the rotated unit vectors.
  auto block = [](const Quaternion& r, const float* d, int i, int j) {
    double sum = 0;
    for (int k = 0; k < 3; ++k) {
      Vector unit{0, 0, 0};
      unit[k] = 1;
      const Vector column = Rotate(r, unit);
      sum += column[i] * d[k] * column[j];
    }
    return sum;
  };
  int index = 0;
  for (int i = 0; i < 6; ++i) {
    for (int j = i; j < 6; ++j, ++index) {
      if (i < 3 && j < 3) {
        e.covariance[index] = block(kWorldToNed, kPositionVariance, i, j);
      } else if (i >= 3 && j >= 3) {
        e.covariance[index] = block(kCameraToBody, kOrientationVariance, i - 3, j - 3);
      } else {
        e.covariance[index] = 0;
      }
    }
  }
  return e;
}

// Runs fw-sim with --mavlink to a node-mavlink receiver; returns what the receiver decoded.
nlohmann::json RoundTrip(const ScratchDir& dir, const std::string& message, const std::string& setup, int port,
                         std::vector<std::map<std::string, std::string>>* rows, std::string* fw_sim_err) {
  const std::string received = dir.File("received-" + message + ".json");
  const std::string command = "cd " + std::string(KESTREL_MAVLINK_PEER_DIR) + " && node receive.js " +
                              std::to_string(port) + " " + received + " 1500";
  FILE* receiver = popen(command.c_str(), "r");
  EXPECT_NE(receiver, nullptr);
  char ready[16] = "";
  EXPECT_NE(std::fgets(ready, sizeof(ready), receiver), nullptr);
  EXPECT_STREQ(ready, "READY\n");
  const std::string csv = dir.File("poses-" + message + ".csv");
  const CommandResult r =
      RunFwSim(dir, "--model " + dir.File("model.kmod") + " --stream " + dir.File("s.kstream") +
                        " --quiet --reset-every 5 --csv " + csv + " --mavlink udp:127.0.0.1:" + std::to_string(port) +
                        " --mavlink-message " + message + " --mavlink-frames " + setup);
  EXPECT_EQ(r.exit_code, 0) << r.err;
  *fw_sim_err = r.err;
  EXPECT_EQ(pclose(receiver), 0);
  *rows = ReadCsv(csv);
  return nlohmann::json::parse(test_support::ReadText(received));
}

TEST(MavlinkRoundTrip, NodeMavlinkDecodesEveryFieldAsConverted) {
  if (!HaveNodeMavlink()) {
    GTEST_SKIP() << "node or node-mavlink is missing: install Node.js and run (cd tests/mavlink && npm ci) to run "
                    "the MAVLink round trip";
  }
  ScratchDir dir;
  WriteTinyModel(dir.File("plain.kmod"), model_file::RandomModelHead::kFullyConnected);
  {  // the model with a pose covariance
    const std::string plain = test_support::ReadText(dir.File("plain.kmod"));
    std::unique_ptr<fb::ModelT> model(fb::GetModel(plain.data())->UnPack());
    model->pose_covariance = std::make_unique<fb::PoseCovarianceT>();
    model->pose_covariance->position_variance.assign(kPositionVariance, kPositionVariance + 3);
    model->pose_covariance->orientation_variance.assign(kOrientationVariance, kOrientationVariance + 3);
    model->pose_covariance->held_out_frames = 50;
    WriteBytes(dir.File("model.kmod"), model_file::Serialize(*model));
  }
  StreamSpec spec;
  spec.frames = 12;
  WriteBytes(dir.File("s.kstream"), StreamBytes(spec));
  // ODOMETRY with the rotation given; VISION_POSITION_ESTIMATE with it fitted to four surveyed points.
  const std::string mount = "camera_to_body" + MatrixText(kCameraToBody) + "\ncamera_in_body 0.12 0 0.05\n";
  const std::string given = dir.Write("given.txt", "# world -> NED\nworld_to_ned" + MatrixText(kWorldToNed) +
                                                       "\nworld_origin_ned 12.5 -3.25 -1.5\n" + mount)
                                .string();
  std::string points = mount;
  for (const Vector& w : {Vector{0, 0, 0}, Vector{10, 0, 0}, Vector{0, 8, 0}, Vector{3, 2, 5}}) {
    const Vector n = Rotate(kWorldToNed, w);
    char line[200];
    std::snprintf(line, sizeof(line), "point %g %g %g %.17g %.17g %.17g\n", w[0], w[1], w[2], n[0] + kWorldOriginNed[0],
                  n[1] + kWorldOriginNed[1], n[2] + kWorldOriginNed[2]);
    points += line;
  }
  const std::string fitted = dir.Write("fitted.txt", points).string();

  const int port = 20000 + int(::getpid() % 20000);
  for (const std::string message : {"odometry", "vision"}) {
    std::vector<std::map<std::string, std::string>> rows;
    std::string err;
    const nlohmann::json got = RoundTrip(dir, message, message == "odometry" ? given : fitted, port, &rows, &err);
    const bool odometry = message == "odometry";
    ASSERT_EQ(rows.size(), 12u);
    EXPECT_EQ(got["crc_errors"], 0);
    EXPECT_EQ(got["unknown"], 0);
    ASSERT_EQ(got["packets"].size(), rows.size()) << err;
    EXPECT_NE(err.find("mavlink: 12 messages sent to udp:127.0.0.1:" + std::to_string(port) + ", 0 failed"),
              std::string::npos)
        << err;
    int resets = 0, checked = 0;
    for (size_t k = 0; k < rows.size(); ++k) {
      const auto& row = rows[k];
      ASSERT_EQ(row.at("status"), "ok");
      if (row.at("reset") == "periodic" || row.at("reset") == "gap") ++resets;
      const Expected e = ExpectedOf(row, resets);
      const nlohmann::json& p = got["packets"][k];
      const nlohmann::json& f = p["fields"];
      const std::string where = message + " frame " + std::to_string(k);
      EXPECT_EQ(p["magic"], 0xFD) << where;
      EXPECT_EQ(p["seq"], k) << where;
      EXPECT_EQ(p["sysid"], 1) << where;
      EXPECT_EQ(p["compid"], 197) << where;
      EXPECT_EQ(p["msgid"], odometry ? 331 : 102) << where;
      EXPECT_EQ(f[odometry ? "time_usec" : "usec"].get<std::string>(), std::to_string(e.time_usec)) << where;
      EXPECT_EQ(f["reset_counter"], e.reset_counter) << where;
      const char* xyz[3] = {"x", "y", "z"};
      for (int i = 0; i < 3; ++i) ExpectNear(Number(f[xyz[i]]), e.position[i], 1e-4, where + " " + xyz[i]);
      const nlohmann::json& covariance = f[odometry ? "pose_covariance" : "covariance"];
      ASSERT_EQ(covariance.size(), 21u);
      for (int i = 0; i < 21; ++i) {
        ExpectNear(Number(covariance[i]), e.covariance[i], 1e-6, where + " covariance " + std::to_string(i));
      }
      if (odometry) {
        for (int i = 0; i < 4; ++i) ExpectNear(Number(f["q"][i]), e.q[i], 2e-6, where + " q" + std::to_string(i));
        EXPECT_EQ(f["frame_id"], 1) << where;         // MAV_FRAME_LOCAL_NED
        EXPECT_EQ(f["child_frame_id"], 12) << where;  // MAV_FRAME_BODY_FRD
        for (const char* v : {"vx", "vy", "vz", "rollspeed", "pitchspeed", "yawspeed"}) {
          EXPECT_TRUE(std::isnan(Number(f[v]))) << where << " " << v;
        }
        EXPECT_TRUE(std::isnan(Number(f["velocity_covariance"][0]))) << where;
        for (int i = 1; i < 21; ++i) EXPECT_EQ(Number(f["velocity_covariance"][i]), 0.0) << where;
        EXPECT_EQ(f["estimator_type"], 2) << where;  // MAV_ESTIMATOR_TYPE_VISION
        EXPECT_EQ(f["quality"], 0) << where;
      } else {
        ExpectNear(Number(f["roll"]), e.roll, 2e-5, where + " roll");
        ExpectNear(Number(f["pitch"]), e.pitch, 2e-5, where + " pitch");
        ExpectNear(Number(f["yaw"]), e.yaw, 2e-5, where + " yaw");
      }
      ++checked;
    }
    EXPECT_EQ(resets, 2);  // before frames 5 and 10
    std::printf("%s: %zu datagrams, %d messages decoded by node-mavlink, every field as converted\n", message.c_str(),
                size_t(got["datagrams"]), checked);
  }
}

}  // namespace
}  // namespace kestrel::fwsim::testing
