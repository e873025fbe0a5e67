// A COLMAP sparse reconstruction's cameras and images, from either of COLMAP's formats:
// cameras.txt + images.txt, or cameras.bin + images.bin (both as COLMAP's model writer
// writes them; points3D is not read). Poses stay as COLMAP stores them, world to camera.
//
// Text: '#' lines are comments. cameras.txt: CAMERA_ID MODEL WIDTH HEIGHT PARAMS...;
// images.txt: two lines per image, IMAGE_ID QW QX QY QZ TX TY TZ CAMERA_ID NAME, then its 2D
// points (possibly an empty line), which are skipped.
// Binary (little-endian): cameras.bin: u64 count, then per camera i32 id, i32 model id, u64
// width, u64 height, f64 params[the model's count]; images.bin: u64 count, then per image
// i32 id, f64 qw qx qy qz, f64 tx ty tz, i32 camera id, the name up to a NUL byte, u64 point
// count, and (f64 x, f64 y, i64 point id) per point.
#ifndef KESTREL_TRAINER_IMPORT_COLMAP_MODEL_H_
#define KESTREL_TRAINER_IMPORT_COLMAP_MODEL_H_

#include <Eigen/Geometry>
#include <filesystem>
#include <string>
#include <vector>

#include "trainer/import/bad_rows.h"
#include "trainer/import/imported_dataset.h"

namespace kestrel::import {

struct ColmapImage {
  int64_t id = 0;
  Eigen::Quaterniond world_to_camera = Eigen::Quaterniond::Identity();  // q_cw
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();                // X_c = R_cw X + t
  int64_t camera_id = 0;
  std::string name;   // relative to the images folder, '/' separated
  std::string where;  // "images.txt:12" / "images.bin: byte 4096", for messages
};

struct ColmapModel {
  bool binary = false;
  std::vector<data::CameraIntrinsics> cameras;
  std::vector<ColmapImage> images;  // in file order
};

// Reads dir/cameras.{txt,bin} and dir/images.{txt,bin} (binary when both formats are there, as
// COLMAP's own reader prefers). A camera or image row that does not parse, a camera of unknown
// model or wrong parameter count, an image of a camera that is not in the model, or a
// quaternion of norm far from 1 goes to `bad` and is left out; a file that cannot be read or a
// truncated binary file throws.
ColmapModel ReadColmapModel(const std::filesystem::path& dir, BadRows* bad);

// The dense depth map COLMAP's patch-match stereo wrote for image `name` in `dir`
// (dense/stereo/depth_maps): NAME.geometric.bin, else NAME.photometric.bin; "" when neither is
// there. The file is a text header "WIDTH&HEIGHT&1&" and then WIDTH * HEIGHT float32 depths
// (column by column in x, COLMAP units along the camera's z axis, 0: none); throws a RowError
// naming the file when it is not one.
std::filesystem::path FindDepthMap(const std::filesystem::path& dir, const std::string& name);

}  // namespace kestrel::import

#endif  // KESTREL_TRAINER_IMPORT_COLMAP_MODEL_H_
