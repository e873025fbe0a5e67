// Fuzz target: the bytes of a dataset's camera file, parsed as both kinds (each refuses the
// other's text): camera-intrinsics.txt (the 3x3 matrix K) -> data::ParseCameraMatrix, and
// cameras.json (an import's camera table) -> data::ParseCameraTable (docs/reliability.md,
// trainer/data/camera_intrinsics.h).
//
// Besides the sanitizers it checks: an accepted file gives cameras with positive finite focal
// lengths, a finite principal point, finite parameters and sizes >= 0 (0: the image's own); a
// refused one throws std::runtime_error naming the file; the same bytes give the same result
// again.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <stdexcept>
#include <string>
#include <vector>

#include "tests/fuzz/label_fuzz_support.h"
#include "trainer/data/camera_intrinsics.h"

namespace kestrel::fuzz {
namespace {

std::string CheckCamera(const data::CameraIntrinsics& camera) {
  FUZZ_CHECK(std::isfinite(camera.fx) && camera.fx > 0, "fx %g", camera.fx);
  FUZZ_CHECK(std::isfinite(camera.fy) && camera.fy > 0, "fy %g", camera.fy);
  FUZZ_CHECK(std::isfinite(camera.cx) && std::isfinite(camera.cy), "principal point %g, %g", camera.cx, camera.cy);
  FUZZ_CHECK(camera.width >= 0 && camera.height >= 0, "size %lld x %lld", static_cast<long long>(camera.width),
             static_cast<long long>(camera.height));
  std::string out = std::to_string(camera.id) + " " + camera.model + " " + std::to_string(camera.width) + "x" +
                    std::to_string(camera.height) + " ";
  for (double p : camera.params) {
    FUZZ_CHECK(std::isfinite(p), "parameter %g", p);
    AppendBits(p, &out);
  }
  for (double v : {camera.fx, camera.fy, camera.cx, camera.cy}) AppendBits(v, &out);
  return out;
}

std::string Parse(std::string_view text, const std::vector<std::string>& text_lines) {
  const size_t lines = text_lines.size();
  std::string out;
  try {
    out += "matrix " + CheckCamera(data::ParseCameraMatrix(text, kLabelFile));
  } catch (const std::runtime_error& error) {
    CheckLocated(error.what(), lines);
    out += std::string("matrix error ") + error.what();
  }
  out += "\n";
  try {
    const data::CameraTable table = data::ParseCameraTable(text, kLabelFile);
    out += "table";
    for (const data::CameraIntrinsics& camera : table.cameras) out += "\n" + CheckCamera(camera);
    for (const auto& [image, id] : table.image_camera) out += "\n" + image + " " + std::to_string(id);
  } catch (const std::runtime_error& error) {
    CheckLocated(error.what(), lines);
    out += std::string("table error ") + error.what();
  }
  return out;
}

}  // namespace
}  // namespace kestrel::fuzz

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  kestrel::fuzz::FuzzLabelText(data, size, kestrel::fuzz::Parse);
  return 0;
}
