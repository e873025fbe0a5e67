// Whether a JPEG decodes cleanly. OpenCV's decoder prints libjpeg's warnings ("Corrupt JPEG
// data: premature end of data segment") on stderr and returns a picture anyway, grey where the
// data ran out or garbled where it was damaged; a frame like that would be trained on, evaluated
// or run onboard as if it were real. Here every warning counts as the error it is.
#ifndef KESTREL_TRAINER_DATA_JPEG_CHECK_H_
#define KESTREL_TRAINER_DATA_JPEG_CHECK_H_

#include <cstddef>
#include <filesystem>
#include <string>

namespace kestrel::data {

// Whether `bytes` start like a JPEG (the SOI marker).
bool LooksLikeJpeg(const void* bytes, size_t size);

// Decodes the whole JPEG (every entropy-coded byte; the output at 1/8 size, which skips most of
// the inverse DCT work) and returns libjpeg's first warning or its error, prefixed "libjpeg: ";
// empty when it decodes without either.
std::string JpegDecodeProblem(const void* bytes, size_t size);

// JpegDecodeProblem of the file `image` when it is a JPEG (by its first bytes, whatever its
// name); empty for another format, which is OpenCV's to judge, and for a file it cannot read
// (the caller's read reports that).
std::string JpegFileProblem(const std::filesystem::path& image);

}  // namespace kestrel::data

#endif  // KESTREL_TRAINER_DATA_JPEG_CHECK_H_
