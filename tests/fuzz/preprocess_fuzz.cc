// Fuzz target: a camera frame (size, stride, format, claimed byte count, pixel bytes) and an
// InputTransform (size, channel order, resize mode, resample filter, shorter side, crop offset,
// multipliers, offsets) -> kestrel::ResizedSize and kestrel::Preprocess (docs/reliability.md).
//
// Input layout (little-endian), then the pixel bytes:
//   int32 frame_width, frame_height, frame_stride; uint32 frame_size_bytes (capped at the pixel
//   bytes present); uint8 frame_format, channel_order, resize_mode, flags (bit 0: give the
//   output one byte short; bits 1-2: the resample filter, 2 and 3 unknown); int32 input_width, input_height,
//   resize_shorter_side, crop_x, crop_y, pixel_multiplier_q16[3], pixel_offset_q16[3].
//
// Besides the sanitizers it checks: an accepted case gives the same bytes twice; the frame
// with its red and blue bytes swapped, read as the other colour format, gives the same bytes;
// an output one byte short is refused.
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <utility>

#include "kestrel/preprocess.h"
#include "tests/fuzz/fuzz_check.h"

namespace kestrel::fuzz {
namespace {

// Outputs larger than this are only checked to be refused when too small (time per iteration).
constexpr size_t kMaxOutputBytes = size_t{1} << 13;

class Reader {
 public:
  Reader(const uint8_t* data, size_t size) : data_(data), size_(size) {}
  template <typename T>
  T Take() {
    T value{};
    if (size_ - used_ >= sizeof(T)) {
      std::memcpy(&value, data_ + used_, sizeof(T));
      used_ += sizeof(T);
    } else {
      used_ = size_;
    }
    return value;
  }
  const uint8_t* rest() const { return data_ + used_; }
  size_t rest_size() const { return size_ - used_; }

 private:
  const uint8_t* data_;
  size_t size_;
  size_t used_ = 0;
};

// Exactly `size` bytes on the heap, so ASan sees any access past the end.
struct Bytes {
  explicit Bytes(size_t size) : data(new uint8_t[size == 0 ? 1 : size]), size(size) {}
  ~Bytes() { delete[] data; }
  Bytes(const Bytes&) = delete;
  Bytes& operator=(const Bytes&) = delete;
  uint8_t* data;
  size_t size;
};

void FuzzPreprocess(const uint8_t* data, size_t size) {
  Reader in(data, size);
  Frame frame;
  frame.width = in.Take<int32_t>();
  frame.height = in.Take<int32_t>();
  frame.stride_bytes = in.Take<int32_t>();
  const uint32_t claimed_bytes = in.Take<uint32_t>();
  frame.format = static_cast<PixelFormat>(in.Take<uint8_t>());
  InputTransform transform;
  transform.order = static_cast<ChannelOrder>(in.Take<uint8_t>());
  transform.mode = static_cast<ResizeMode>(in.Take<uint8_t>());
  const uint8_t flags = in.Take<uint8_t>();
  transform.resample = static_cast<ResampleFilter>((flags >> 1) & 3);  // 2 and 3: unknown filters
  transform.width = in.Take<int32_t>();
  transform.height = in.Take<int32_t>();
  transform.resize_shorter_side = in.Take<int32_t>();
  CropOffset crop;
  crop.x = in.Take<int32_t>();
  crop.y = in.Take<int32_t>();
  for (int32_t& m : transform.pixel_multiplier_q16) m = in.Take<int32_t>();
  for (int32_t& o : transform.pixel_offset_q16) o = in.Take<int32_t>();

  Bytes pixels(in.rest_size());
  if (pixels.size > 0) std::memcpy(pixels.data, in.rest(), pixels.size);
  frame.pixels = pixels.data;
  frame.size_bytes = claimed_bytes < pixels.size ? claimed_bytes : pixels.size;

  int32_t resized_width = 0, resized_height = 0;
  (void)ResizedSize(frame, transform, &resized_width, &resized_height);

  // The output size the transform asks for, when it is a sane product.
  const int64_t channels = transform.order == ChannelOrder::kGray ? 1 : 3;
  const bool sane = transform.width > 0 && transform.height > 0 && transform.width <= kMaxImageSide &&
                    transform.height <= kMaxImageSide;
  const size_t needed = sane ? size_t(int64_t{transform.width} * transform.height * channels) : 16;
  if (needed > kMaxOutputBytes) {
    Bytes out(kMaxOutputBytes);
    const Status status = Preprocess(frame, transform, crop, reinterpret_cast<int8_t*>(out.data), out.size);
    FUZZ_CHECK(!status.ok(), "accepted %zu output bytes for %dx%dx%lld", out.size, transform.width, transform.height,
               static_cast<long long>(channels));
    return;
  }
  if ((flags & 1) != 0 && needed > 0) {
    Bytes short_out(needed - 1);
    FUZZ_CHECK(!Preprocess(frame, transform, crop, reinterpret_cast<int8_t*>(short_out.data), short_out.size).ok(),
               "accepted an output one byte short");
  }
  Bytes out(needed);
  if (!Preprocess(frame, transform, crop, reinterpret_cast<int8_t*>(out.data), out.size).ok()) return;

  Bytes again(needed);
  FUZZ_CHECK(Preprocess(frame, transform, crop, reinterpret_cast<int8_t*>(again.data), again.size).ok(),
             "second run refused");
  FUZZ_CHECK(std::memcmp(out.data, again.data, needed) == 0, "two runs gave different bytes");

  if (frame.format == PixelFormat::kRgb888 || frame.format == PixelFormat::kBgr888) {
    // The same picture with red and blue swapped in every pixel, named as the other format.
    Bytes swapped(pixels.size);
    if (pixels.size > 0) std::memcpy(swapped.data, pixels.data, pixels.size);
    for (int32_t y = 0; y < frame.height; ++y) {
      uint8_t* row = swapped.data + size_t(y) * size_t(frame.stride_bytes);
      for (int32_t x = 0; x < frame.width; ++x) std::swap(row[3 * x], row[3 * x + 2]);
    }
    Frame other = frame;
    other.pixels = swapped.data;
    other.format = frame.format == PixelFormat::kRgb888 ? PixelFormat::kBgr888 : PixelFormat::kRgb888;
    Bytes other_out(needed);
    FUZZ_CHECK(Preprocess(other, transform, crop, reinterpret_cast<int8_t*>(other_out.data), other_out.size).ok(),
               "the colour-swapped frame was refused");
    FUZZ_CHECK(std::memcmp(out.data, other_out.data, needed) == 0, "RGB and BGR of one picture differ");
  }
}

}  // namespace
}  // namespace kestrel::fuzz

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  kestrel::fuzz::FuzzPreprocess(data, size);
  return 0;
}
