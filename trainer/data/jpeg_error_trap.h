// libjpeg's error handling for the loader's JPEG readers (jpeg_check.cc, image_file.cc): an error
// keeps its text and leaves the decode by longjmp (libjpeg must not return to its caller).
#ifndef KESTREL_TRAINER_DATA_JPEG_ERROR_TRAP_H_
#define KESTREL_TRAINER_DATA_JPEG_ERROR_TRAP_H_

#include <csetjmp>
#include <cstdio>

#include <jpeglib.h>

namespace kestrel::data {

struct JpegErrorTrap {
  jpeg_error_mgr manager;  // first: libjpeg hands back a pointer to it
  std::jmp_buf escape;
  char message[JMSG_LENGTH_MAX] = {};
};

// error_exit: the first message kept (a warning handler may have kept one already), then out.
[[noreturn]] inline void JpegExitOnError(j_common_ptr info) {
  JpegErrorTrap* trap = reinterpret_cast<JpegErrorTrap*>(info->err);
  if (trap->message[0] == '\0') info->err->format_message(info, trap->message);
  std::longjmp(trap->escape, 1);
}

}  // namespace kestrel::data

#endif  // KESTREL_TRAINER_DATA_JPEG_ERROR_TRAP_H_
