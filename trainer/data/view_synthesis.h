// New views of a frame for training: the image a camera at another pose would have taken, and
// that pose as its label (issue 17; docs/augmentation.md).
//
// A turn of the camera about its centre needs only the intrinsics: the new view shows the old
// one through the homography H = K R K^-1 (exact for every scene). A move needs depth: each
// pixel moves by its own depth, forward-warped here with a z-buffer. In both, part of the new
// view was never seen by the old camera: those pixels are unknown and filled by UnknownFill.
#ifndef KESTREL_TRAINER_DATA_VIEW_SYNTHESIS_H_
#define KESTREL_TRAINER_DATA_VIEW_SYNTHESIS_H_

#include <Eigen/Core>
#include <cstdint>
#include <filesystem>
#include <opencv2/core.hpp>
#include <string>

#include "trainer/data/camera_intrinsics.h"
#include "trainer/data/unknown_fill.h"
#include "trainer/geometry/pose.h"

namespace kestrel::data {

// K (pixels) of `camera` for an image of width x height (ForImageSize).
Eigen::Matrix3d CameraMatrix(const CameraIntrinsics& camera, int width, int height);

// How an OpenCV warp of `image` (warpAffine, warpPerspective) fills the pixels outside it, as
// `fill` says: the constant 0, the image's border repeated, or the image's mean colour.
struct WarpBorder {
  int mode = 0;  // cv::BorderTypes
  cv::Scalar value;
};
WarpBorder WarpBorderFor(UnknownFill fill, const cv::Mat& image);

// The view of the camera turned by `rotation` about its centre (geometry::MoveCamera with no
// translation: R_wc' = R_wc R): pixel p' shows the old image at H p', H = K R K^-1,
// interpolated bilinearly; pixels whose H p' lies outside the old image are unknown.
cv::Mat RotateView(const cv::Mat& image, const CameraIntrinsics& camera, const Eigen::Matrix3d& rotation,
                   UnknownFill fill);

// A depth image as metres (CV_32F, 0 = no depth) from a 7-Scenes depth PNG: 16-bit
// millimetres, 0 and 65535 meaning none. Throws naming the file when it is not a 16-bit image.
cv::Mat ReadDepthPng(const std::filesystem::path& file);

struct ViewWarp {
  cv::Mat image;  // CV_8UC3, the source's size
  // 255 where a source pixel landed, 128 where a one-pixel crack between landed pixels was
  // closed from its nearest neighbour, 0 where the view is unknown (filled).
  cv::Mat known;
  int landed = 0;  // pixels with 255
};

// Forward warp of `image` (8-bit, 3 channels) taken at `source` with per-pixel depth `depth_m`
// (metres along the optical axis, CV_32F, same size, 0 = none; colour and depth taken as
// registered) to the view of a camera at `target`, both with `camera`'s intrinsics. Every
// pixel with depth is back-projected, moved into the target camera and splatted to its nearest
// pixel, the nearest surface winning (z-buffer). Throws std::invalid_argument for images of
// other types or sizes.
ViewWarp WarpToPose(const cv::Mat& image, const cv::Mat& depth_m, const CameraIntrinsics& camera,
                    const geometry::CameraPose& source, const geometry::CameraPose& target, UnknownFill fill);

}  // namespace kestrel::data

#endif  // KESTREL_TRAINER_DATA_VIEW_SYNTHESIS_H_
