// The pinhole intrinsics of the cameras that took a dataset's frames, and where they come from.
//
// cameras.json (written by every import; trainer/import/imported_dataset.h):
//   {"cameras": [{"id": 1, "model": "PINHOLE", "width": 640, "height": 480,
//                 "params": [585, 585, 320, 240], "fx": 585, "fy": 585, "cx": 320, "cy": 240}],
//    "images": {"../images/seq-01/frame-000000.color.jpg": 1, ...}}
// "params" are the camera model's own (COLMAP's order for COLMAP models); fx, fy, cx, cy are
// the pinhole part in pixels, pixel centres at integer coordinates as in COLMAP and OpenCV.
// "images" maps each image, written as in the pose list, to its camera's id.
//
// camera-intrinsics.txt: the 3x3 matrix K, row by row (the 7-Scenes copies in ../shared/data
// and every `kestrel synth` scene have one).
#ifndef KESTREL_TRAINER_DATA_CAMERA_INTRINSICS_H_
#define KESTREL_TRAINER_DATA_CAMERA_INTRINSICS_H_

#include <cstdint>
#include <filesystem>
#include <map>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace kestrel::data {

struct CameraIntrinsics {
  int64_t id = 0;
  std::string model;  // COLMAP's model name ("PINHOLE", "SIMPLE_RADIAL", ...)
  int64_t width = 0;  // the image size the values are for; 0: the image's own size
  int64_t height = 0;
  std::vector<double> params;
  double fx = 0, fy = 0, cx = 0, cy = 0;
};

// A pinhole camera of focal lengths fx, fy and principal point (cx, cy), for images of
// width x height (0 x 0: whatever size the image has).
CameraIntrinsics Pinhole(double fx, double fy, double cx, double cy, int64_t width = 0, int64_t height = 0);

// 7-Scenes' published Kinect colour camera: fx = fy = 585, (cx, cy) = (320, 240), 640 x 480
// (the values in its camera-intrinsics.txt and in tsdf-fusion).
CameraIntrinsics SevenScenesCamera();

// The intrinsics scaled to an image of width x height (an image resized from the size they
// were given for): fx, cx by width / this.width, fy, cy by height / this.height, with pixel
// centres kept at integer coordinates. Throws when the aspect ratios differ by more than 1%
// (a crop, not a resize, which the values cannot follow).
CameraIntrinsics ForImageSize(const CameraIntrinsics& camera, int64_t width, int64_t height);

// cameras.json of a dataset folder.
struct CameraTable {
  std::vector<CameraIntrinsics> cameras;
  std::map<std::string, int64_t> image_camera;  // image as in the pose list -> camera id
  // The camera of an image as data::LoadDataset gives it (root / name, or the absolute name);
  // nullptr when unknown.
  const CameraIntrinsics* Find(const std::filesystem::path& root, const std::filesystem::path& image) const;
};
// Throws naming the file (and what is wrong) when it does not parse.
CameraTable ReadCameraTable(const std::filesystem::path& root);
// The same from the file's bytes; `file` is the name errors give.
CameraTable ParseCameraTable(std::string_view text, const std::filesystem::path& file);
constexpr const char* kCameraTableFile = "cameras.json";
constexpr const char* kCameraMatrixFile = "camera-intrinsics.txt";

// Reads camera-intrinsics.txt; throws naming the file when it is not a camera matrix.
CameraIntrinsics ReadCameraMatrix(const std::filesystem::path& file);
CameraIntrinsics ParseCameraMatrix(std::string_view text, const std::filesystem::path& file);

// The intrinsics of `image` of the dataset in `root`: from cameras.json when it has one (an
// import's), else from camera-intrinsics.txt, else nullopt. `from` says which file. Throws when
// the file does not parse.
std::optional<CameraIntrinsics> DatasetIntrinsics(const std::filesystem::path& root, const std::filesystem::path& image,
                                                  std::string* from);

}  // namespace kestrel::data

#endif  // KESTREL_TRAINER_DATA_CAMERA_INTRINSICS_H_
