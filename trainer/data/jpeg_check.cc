#include "trainer/data/jpeg_check.h"

#include <csetjmp>
#include <cstdio>
#include <fstream>
#include <iterator>

#include "trainer/data/jpeg_error_trap.h"

namespace kestrel::data {
namespace {

// msg_level -1 is a warning (corrupt data libjpeg worked around); higher levels are trace
// messages, which say nothing about the data.
void KeepFirstWarning(j_common_ptr info, int msg_level) {
  JpegErrorTrap* trap = reinterpret_cast<JpegErrorTrap*>(info->err);
  if (msg_level < 0 && trap->message[0] == '\0') info->err->format_message(info, trap->message);
}

}  // namespace

bool LooksLikeJpeg(const void* bytes, size_t size) {
  const auto* b = static_cast<const unsigned char*>(bytes);
  return size >= 2 && b[0] == 0xFF && b[1] == 0xD8;
}

std::string JpegDecodeProblem(const void* bytes, size_t size) {
  jpeg_decompress_struct info{};  // zeroed: jpeg_destroy_decompress is safe at any point
  JpegErrorTrap trap;
  info.err = jpeg_std_error(&trap.manager);
  trap.manager.error_exit = JpegExitOnError;
  trap.manager.emit_message = KeepFirstWarning;
  // Between setjmp and the longjmp that may return to it only libjpeg's own memory changes (the
  // row buffer is its pool's), so nothing is left half-updated when an error comes back here.
  if (setjmp(trap.escape) == 0) {
    jpeg_create_decompress(&info);
    jpeg_mem_src(&info, static_cast<const unsigned char*>(bytes), static_cast<unsigned long>(size));
    jpeg_read_header(&info, TRUE);
    info.scale_num = 1;
    info.scale_denom = 8;
    info.out_color_space = JCS_GRAYSCALE;
    jpeg_start_decompress(&info);
    JSAMPARRAY row = (*info.mem->alloc_sarray)(reinterpret_cast<j_common_ptr>(&info), JPOOL_IMAGE,
                                               info.output_width * JDIMENSION(info.output_components), 1);
    while (info.output_scanline < info.output_height) jpeg_read_scanlines(&info, row, 1);
    jpeg_finish_decompress(&info);
  }
  jpeg_destroy_decompress(&info);
  return trap.message[0] == '\0' ? std::string() : std::string("libjpeg: ") + trap.message;
}

std::string JpegFileProblem(const std::filesystem::path& image) {
  std::ifstream in(image, std::ios::binary);
  const std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  if (!LooksLikeJpeg(bytes.data(), bytes.size())) return {};
  return JpegDecodeProblem(bytes.data(), bytes.size());
}

}  // namespace kestrel::data
