// Decoding an image a user gave (a dataset's frames and depth maps, `kestrel run`'s images, the
// thumbnail baseline's, a video's frames) only once its header says it is of a size Kestrel
// handles. A PNG of 3 MB can claim 32000 x 32000 pixels: OpenCV (whose own limit is 2^30
// pixels) then allocates 3 GB and decodes for 8 s, per frame and per loader thread. The header
// is read with libpng (png_read_info) or libjpeg (jpeg_read_header), the libraries OpenCV
// decodes with, before any pixel is; a JPEG is then decoded once by libjpeg to hear its
// warnings (jpeg_check.h).
//
// The bounds (docs/reliability.md): each side at most kMaxImageSide pixels and at most
// kMaxImagePixels in all. 50 megapixels is a 45 MP full-frame camera's or a 48 / 50 MP phone's
// full-resolution photo, 6x an 8K video frame, 150 MB as 8-bit BGR; the network sees a few
// hundred pixels a side, so larger frames only cost memory and decode time (downscale them
// once: that is faster than decoding them every epoch). 16384 a side leaves room for panoramas
// (16384 x 3000) and refuses a strip of 1 x 50M pixels. No flag raises them.
//
// Kestrel reads PNG and JPEG frames only: those are the formats whose header it reads with a
// library it links (7-Scenes, Cambridge Landmarks, COLMAP imports, `kestrel import video` and
// `kestrel synth` all use them).
#ifndef KESTREL_TRAINER_DATA_IMAGE_FILE_H_
#define KESTREL_TRAINER_DATA_IMAGE_FILE_H_

#include <cstdint>
#include <filesystem>
#include <string>

#include <opencv2/core/mat.hpp>

namespace kestrel::data {

inline constexpr int64_t kMaxImageSide = 16384;
inline constexpr int64_t kMaxImagePixels = 50'000'000;

// What is wrong with an image of `width` x `height` pixels ("32000 x 32000 pixels (1024.0
// megapixels): more than ..."); empty when it lies within the bounds.
std::string ImageSizeProblem(int64_t width, int64_t height);

struct ImageHeader {
  int64_t width = 0;
  int64_t height = 0;
};

// Reads the header of the PNG or JPEG `file` (nothing beyond it) into `header`; returns what
// is wrong (not a PNG or JPEG, a header the library refuses, a size out of bounds: the size
// included), empty when the image may be decoded.
std::string ImageHeaderProblem(const std::filesystem::path& file, ImageHeader* header = nullptr);

// The image as cv::imread(file, imread_flags) decodes it, once ImageHeaderProblem and, for a
// JPEG, JpegFileProblem found nothing wrong. Throws std::runtime_error starting with the file
// name and saying what is wrong (a file that cannot be read, a size out of bounds, a corrupt
// JPEG, data OpenCV cannot decode).
cv::Mat ReadImageFile(const std::filesystem::path& file, int imread_flags);

}  // namespace kestrel::data

#endif  // KESTREL_TRAINER_DATA_IMAGE_FILE_H_
