#include "trainer/data/image_file.h"

#include <png.h>

#include <cerrno>
#include <csetjmp>
#include <cstdio>
#include <cstring>
#include <memory>
#include <stdexcept>
#include <system_error>

#include <jpeglib.h>
#include <opencv2/imgcodecs.hpp>

#include "trainer/data/jpeg_check.h"
#include "trainer/data/jpeg_error_trap.h"

namespace kestrel::data {
namespace {

namespace fs = std::filesystem;

struct FileCloser {
  void operator()(std::FILE* f) const { std::fclose(f); }
};
using File = std::unique_ptr<std::FILE, FileCloser>;

// libpng's and libjpeg's errors come back through longjmp; only plain data lives between the
// setjmp and the longjmp that may return to it.
struct PngTrap {
  std::jmp_buf escape;
  char message[256] = {};
};

void PngError(png_structp png, png_const_charp message) {
  auto* trap = static_cast<PngTrap*>(png_get_error_ptr(png));
  std::snprintf(trap->message, sizeof(trap->message), "%s", message);
  std::longjmp(trap->escape, 1);
}

void PngWarning(png_structp, png_const_charp) {}  // an ancillary chunk's trouble: the decode judges the rest

// Reads the IHDR (png_read_info stops before the image data); returns libpng's error, if any.
std::string ReadPngHeader(std::FILE* file, ImageHeader* header) {
  PngTrap trap;
  png_structp png = png_create_read_struct(PNG_LIBPNG_VER_STRING, &trap, PngError, PngWarning);
  if (png == nullptr) return "libpng: cannot start a read";
  png_infop info = png_create_info_struct(png);
  if (info == nullptr) {
    png_destroy_read_struct(&png, nullptr, nullptr);
    return "libpng: cannot start a read";
  }
  if (setjmp(trap.escape) == 0) {
    // libpng's own limit (1,000,000 a side) is far beyond ours, which the caller checks.
    png_init_io(png, file);
    png_read_info(png, info);
    png_uint_32 width = 0, height = 0;
    int depth = 0, colour = 0;
    png_get_IHDR(png, info, &width, &height, &depth, &colour, nullptr, nullptr, nullptr);
    header->width = width;
    header->height = height;
  }
  png_destroy_read_struct(&png, &info, nullptr);
  return trap.message[0] == '\0' ? std::string() : std::string("libpng: ") + trap.message;
}

void JpegMessage(j_common_ptr, int) {}  // warnings: JpegFileProblem judges the whole file later

// Reads the markers up to the first scan's (jpeg_read_header); returns libjpeg's error, if any.
std::string ReadJpegHeader(std::FILE* file, ImageHeader* header) {
  jpeg_decompress_struct info{};  // zeroed: jpeg_destroy_decompress is safe at any point
  JpegErrorTrap trap;
  info.err = jpeg_std_error(&trap.manager);
  trap.manager.error_exit = JpegExitOnError;
  trap.manager.emit_message = JpegMessage;
  if (setjmp(trap.escape) == 0) {
    jpeg_create_decompress(&info);
    jpeg_stdio_src(&info, file);
    jpeg_read_header(&info, TRUE);
    header->width = info.image_width;
    header->height = info.image_height;
  }
  jpeg_destroy_decompress(&info);
  return trap.message[0] == '\0' ? std::string() : std::string("libjpeg: ") + trap.message;
}

std::string Megapixels(int64_t pixels) {
  char text[32];
  std::snprintf(text, sizeof(text), "%.1f", double(pixels) / 1e6);
  return text;
}

}  // namespace

std::string ImageSizeProblem(int64_t width, int64_t height) {
  const std::string size = std::to_string(width) + " x " + std::to_string(height) + " pixels";
  if (width < 1 || height < 1) return size + ": an image has at least one pixel";
  const std::string bounds = " (Kestrel decodes images of at most " + std::to_string(kMaxImageSide) +
                             " pixels a side and " + Megapixels(kMaxImagePixels) +
                             " megapixels; downscale larger frames once)";
  if (width > kMaxImageSide || height > kMaxImageSide) {
    return size + ": a side is over " + std::to_string(kMaxImageSide) + " pixels" + bounds;
  }
  if (width * height > kMaxImagePixels) {
    return size + " (" + Megapixels(width * height) + " megapixels): over " + Megapixels(kMaxImagePixels) +
           " megapixels" + bounds;
  }
  return {};
}

std::string ImageHeaderProblem(const fs::path& file, ImageHeader* header) {
  ImageHeader local;
  if (header == nullptr) header = &local;
  *header = ImageHeader();
  std::error_code error;
  if (fs::is_directory(file, error)) return "is a folder, not an image file";
  const File in(std::fopen(file.c_str(), "rb"));
  if (!in) return std::string("cannot read: ") + std::strerror(errno);
  unsigned char signature[8] = {};
  const size_t got = std::fread(signature, 1, sizeof(signature), in.get());
  if (got == 0) return "is empty (0 bytes)";
  std::rewind(in.get());
  std::string problem;
  if (got == sizeof(signature) && png_sig_cmp(signature, 0, sizeof(signature)) == 0) {
    problem = ReadPngHeader(in.get(), header);
  } else if (LooksLikeJpeg(signature, got)) {
    problem = ReadJpegHeader(in.get(), header);
  } else {
    return "is neither a PNG nor a JPEG (the formats whose header Kestrel reads before decoding)";
  }
  if (!problem.empty()) return "has a header that does not read (" + problem + ")";
  return ImageSizeProblem(header->width, header->height);
}

cv::Mat ReadImageFile(const fs::path& file, int imread_flags) {
  const std::string name = file.string();
  const std::string header_problem = ImageHeaderProblem(file);
  if (!header_problem.empty()) throw std::runtime_error(name + ": " + header_problem);
  // OpenCV returns a truncated or damaged JPEG's picture (grey where the data ran out) with a
  // warning on stderr only.
  const std::string jpeg_problem = JpegFileProblem(file);
  if (!jpeg_problem.empty()) throw std::runtime_error(name + ": corrupt JPEG (" + jpeg_problem + ")");
  cv::Mat image;
  try {
    image = cv::imread(name, imread_flags);
  } catch (const cv::Exception& e) {
    throw std::runtime_error(name + ": does not decode (" + e.msg + ")");
  }
  if (image.empty()) throw std::runtime_error(name + ": does not decode");
  return image;
}

}  // namespace kestrel::data
