#include "kestrel/preprocess.h"

#include <cinttypes>
#include <cmath>
#include <cstdint>

#include "kernels/optimized/parallel.h"

namespace kestrel {
namespace {

constexpr int kWeightBits = 11;  // bilinear tap weights, Q11 (as OpenCV's INTER_LINEAR)
constexpr int32_t kWeightOne = 1 << kWeightBits;
constexpr int kPixelFractionBits = 2 * kWeightBits;   // P: two Q11 weights times an 8-bit pixel
constexpr int kTotalShift = kPixelFractionBits + 16;  // ... times a Q16 multiplier

// x / 2^exponent rounded half away from zero, for int64 (gemmlowp's RoundingDivideByPOT
// asserts exponent <= 31; this stage needs 38).
int64_t RoundingDivideByPowerOfTwo(int64_t x, int exponent) {
  const int64_t mask = (int64_t{1} << exponent) - 1;
  const int64_t remainder = x & mask;
  const int64_t threshold = (mask >> 1) + (x < 0 ? 1 : 0);
  return (x >> exponent) + (remainder > threshold ? 1 : 0);
}

// One axis of the bilinear map: the two source indices and the Q11 weight of the second.
struct Tap {
  int32_t first;
  int32_t second;
  int32_t weight_second;
};

// Output index `index` of an axis resized from `source` to `resized` samples, offset by `crop`.
Tap ComputeTap(int32_t index, int32_t crop, int32_t source, int32_t resized) {
  const int64_t numerator = (2 * int64_t{index + crop} + 1) * source * (int64_t{1} << 15);
  int64_t u = numerator / resized - (int64_t{1} << 15);  // numerator > 0: division floors
  if (u < 0) u = 0;
  Tap tap;
  tap.first = static_cast<int32_t>(u >> 16);
  if (tap.first >= source - 1) {
    tap.first = tap.second = source - 1;
    tap.weight_second = 0;
  } else {
    tap.second = tap.first + 1;
    tap.weight_second = static_cast<int32_t>(((u & 0xFFFF) + 16) >> (16 - kWeightBits));
  }
  return tap;
}

// True when `filter` averages boxes on an axis reduced from `source` to `resized` (step 2').
bool AxisUsesArea(ResampleFilter filter, int32_t source, int32_t resized) {
  return filter == ResampleFilter::kAreaWhenReducing && int64_t{source} > 2 * int64_t{resized};
}

// One axis of the area path (steps 2' and 4'): the source indices first..last, the weights of the
// first and the last, and (AxisWeights::middle) the one weight of every index between them.
struct BoxTap {
  int32_t first;
  int32_t last;
  uint32_t weight_first;
  uint32_t weight_last;
};

// What every tap of an axis shares: the weight of the indices between first and last, and the
// weights' sum T (Ws for box taps, 2048 for bilinear ones).
struct AxisWeights {
  bool area;
  uint32_t middle;
  uint32_t total;
};

AxisWeights AxisWeightsOf(ResampleFilter filter, int32_t source, int32_t resized) {
  const bool area = AxisUsesArea(filter, source, resized);
  return AxisWeights{area, area ? uint32_t(resized) : 0u, area ? uint32_t(source) : uint32_t(kWeightOne)};
}

// Output index `index` of an axis: box taps where it reduces by more than 2, else the bilinear
// taps of ComputeTap as a box with nothing between first and last.
BoxTap ComputeBoxTap(int32_t index, int32_t crop, int32_t source, int32_t resized, const AxisWeights& axis) {
  if (!axis.area) {
    const Tap tap = ComputeTap(index, crop, source, resized);
    return BoxTap{tap.first, tap.second, uint32_t(kWeightOne - tap.weight_second), uint32_t(tap.weight_second)};
  }
  const int64_t begin = int64_t{index + crop} * source;  // [begin, end) in units of 1 / resized pixel
  const int64_t end = begin + source;
  BoxTap tap;
  tap.first = static_cast<int32_t>(begin / resized);
  tap.last = static_cast<int32_t>((end - 1) / resized);
  tap.weight_first = static_cast<uint32_t>((tap.first + 1) * int64_t{resized} - begin);
  tap.weight_last = static_cast<uint32_t>(end - tap.last * int64_t{resized});
  return tap;
}

// Where a pixel's channels come from, fixed once per frame so that the inner loop has no
// branches: a colour network reads byte index[c] of each source pixel (all 0 for a gray frame);
// a gray network of a colour frame computes Y = (77 R + 150 G + 29 B + 128) >> 8 from the bytes
// index[0] (R), 1 (G) and index[2] (B).
struct ChannelSource {
  int index[3];
};

ChannelSource SourceOf(PixelFormat format, ChannelOrder order) {
  ChannelSource s{{0, 0, 0}};
  if (format == PixelFormat::kGray8) return s;
  const bool frame_is_rgb = format == PixelFormat::kRgb888;
  if (order == ChannelOrder::kGray) {
    s.index[0] = frame_is_rgb ? 0 : 2;
    s.index[1] = 1;
    s.index[2] = frame_is_rgb ? 2 : 0;
    return s;
  }
  const bool network_is_rgb = order == ChannelOrder::kRgb;
  for (int c = 0; c < 3; ++c) s.index[c] = frame_is_rgb == network_is_rgb ? c : 2 - c;
  return s;
}

// Channel c of the pixel at p: kLuma for a gray network of a colour frame.
template <bool kLuma>
inline int32_t Sample(const uint8_t* p, const ChannelSource& s, int c) {
  if (kLuma) return (77 * p[s.index[0]] + 150 * p[s.index[1]] + 29 * p[s.index[2]] + 128) >> 8;
  return p[s.index[c]];
}

// Step 3's YUV constants (preprocess.h): y0, then cy, crv, cgu, cgv, cbu in Q16.
struct YuvCoefficients {
  int32_t y0;
  int32_t cy, crv, cgu, cgv, cbu;
};

YuvCoefficients CoefficientsOf(YuvEncoding encoding) {
  switch (encoding) {
    case YuvEncoding::kBt601Limited:
      return {16, 76309, 104597, 25675, 53279, 132201};
    case YuvEncoding::kBt601Full:
      return {0, 65536, 91881, 22553, 46802, 116130};
    case YuvEncoding::kBt709Limited:
      return {16, 76309, 117489, 13975, 34925, 138438};
    case YuvEncoding::kBt709Full:
      return {0, 65536, 103206, 12276, 30679, 121609};
  }
  return {0, 0, 0, 0, 0, 0};  // not reached: CheckFrame rejects other values
}

inline uint8_t ClampByte(int32_t v) { return static_cast<uint8_t>(v < 0 ? 0 : (v > 255 ? 255 : v)); }

// The YUV rule of step 3, written once: every path and YuvToRgb call it.
inline void ConvertYuv(int32_t y, int32_t cb, int32_t cr, const YuvCoefficients& k, uint8_t* rgb) {
  const int32_t luma = k.cy * (y - k.y0) + (1 << 15);
  const int32_t u = cb - 128;
  const int32_t v = cr - 128;
  rgb[0] = ClampByte((luma + k.crv * v) >> 16);
  rgb[1] = ClampByte((luma - k.cgu * u - k.cgv * v) >> 16);
  rgb[2] = ClampByte((luma + k.cbu * u) >> 16);
}

// Where a YUV format keeps its samples: pixel (x, y) has its luma at
// luma_plane[y * stride + x * luma_step + luma_offset] and its chroma at
// chroma plane[(y >> chroma_row_shift) * stride + (x >> 1) * chroma_step + offset].
struct YuvLayout {
  int32_t luma_step, luma_offset;
  int cb_plane, cr_plane;  // -1: the first plane (frame.pixels), else frame.chroma[i]
  int32_t cb_offset, cr_offset, chroma_step;
  int chroma_row_shift;
};

YuvLayout LayoutOf(PixelFormat format) {
  switch (format) {
    case PixelFormat::kNv12:
      return {1, 0, 0, 0, 0, 1, 2, 1};
    case PixelFormat::kNv21:
      return {1, 0, 0, 0, 1, 0, 2, 1};
    case PixelFormat::kI420:
      return {1, 0, 0, 1, 0, 0, 1, 1};
    case PixelFormat::kYuyv:
      return {2, 0, -1, -1, 1, 3, 4, 0};
    case PixelFormat::kUyvy:
      return {2, 1, -1, -1, 0, 2, 4, 0};
    case PixelFormat::kRgb888:
    case PixelFormat::kBgr888:
    case PixelFormat::kGray8:
      break;
  }
  return {1, 0, -1, -1, 0, 0, 0, 0};  // packed formats have no YUV layout
}

// Source pixels of a packed frame (RGB888, BGR888, GRAY8), read in place.
class PackedReader {
 public:
  using Row = const uint8_t*;
  explicit PackedReader(const Frame& frame)
      : pixels_(frame.pixels), stride_(size_t(frame.stride_bytes)), bpp_(size_t(BytesPerPixel(frame.format))) {}
  Row RowAt(int32_t y) const { return pixels_ + size_t(y) * stride_; }
  // The bytes of pixel x of `row` (`scratch` unused).
  const uint8_t* Pixel(Row row, int32_t x, uint8_t* /*scratch*/) const { return row + size_t(x) * bpp_; }
  // The bytes of pixels [begin, end) of row y, contiguous (`scratch` unused).
  const uint8_t* Span(int32_t y, int32_t begin, int32_t /*end*/, uint8_t* /*scratch*/) const {
    return RowAt(y) + size_t(begin) * bpp_;
  }

 private:
  const uint8_t* pixels_;
  size_t stride_;
  size_t bpp_;
};

// Source pixels of a YUV frame, converted to RGB888 (step 3) into the caller's scratch as read.
class YuvReader {
 public:
  struct Row {
    const uint8_t* luma;
    const uint8_t* cb;
    const uint8_t* cr;
  };
  explicit YuvReader(const Frame& frame)
      : frame_(frame), layout_(LayoutOf(frame.format)), k_(CoefficientsOf(frame.encoding)) {}
  Row RowAt(int32_t y) const {
    const int32_t chroma_row = y >> layout_.chroma_row_shift;
    return Row{frame_.pixels + size_t(y) * size_t(frame_.stride_bytes) + layout_.luma_offset,
               PlaneRow(layout_.cb_plane, chroma_row) + layout_.cb_offset,
               PlaneRow(layout_.cr_plane, chroma_row) + layout_.cr_offset};
  }
  // Pixel x of `row` as R, G, B in `scratch` (3 bytes).
  const uint8_t* Pixel(const Row& row, int32_t x, uint8_t* scratch) const {
    const size_t chroma = size_t(x >> 1) * size_t(layout_.chroma_step);
    ConvertYuv(row.luma[size_t(x) * size_t(layout_.luma_step)], row.cb[chroma], row.cr[chroma], k_, scratch);
    return scratch;
  }
  // Pixels [begin, end) of row y as RGB888 in `scratch` (3 (end - begin) bytes).
  const uint8_t* Span(int32_t y, int32_t begin, int32_t end, uint8_t* scratch) const {
    const Row row = RowAt(y);
    for (int32_t x = begin; x < end; ++x) Pixel(row, x, scratch + 3 * size_t(x - begin));
    return scratch;
  }

 private:
  const uint8_t* PlaneRow(int plane, int32_t row) const {
    if (plane < 0) return frame_.pixels + size_t(row) * size_t(frame_.stride_bytes);
    return frame_.chroma[plane].data + size_t(row) * size_t(frame_.chroma[plane].stride_bytes);
  }

  const Frame& frame_;
  YuvLayout layout_;
  YuvCoefficients k_;
};

// Checks that `plane` of `frame` holds `rows` rows of `row_bytes` bytes.
Status CheckPlane(const char* name, const uint8_t* data, size_t size_bytes, int32_t stride_bytes, int64_t row_bytes,
                  int32_t rows) {
  if (data == nullptr) return Status::Error(StatusCode::kInvalidArgument, "frame: %s is null", name);
  if (stride_bytes < row_bytes) {
    return Status::Error(StatusCode::kInvalidArgument,
                         "frame: %s stride %" PRId32 " bytes is less than a row (%lld bytes)", name, stride_bytes,
                         static_cast<long long>(row_bytes));
  }
  const int64_t needed = int64_t{stride_bytes} * (rows - 1) + row_bytes;
  if (static_cast<uint64_t>(needed) > size_bytes) {
    return Status::Error(StatusCode::kInvalidArgument,
                         "frame: %s of %" PRId32 " rows of %lld bytes with stride %" PRId32
                         " needs %lld bytes, buffer has %llu",
                         name, rows, static_cast<long long>(row_bytes), stride_bytes, static_cast<long long>(needed),
                         static_cast<unsigned long long>(size_bytes));
  }
  return Status::Ok();
}

// The chroma planes of a YUV frame (the first plane is checked by CheckFrame).
Status CheckChroma(const Frame& frame) {
  const char* format = FormatName(frame.format);
  const bool half_height =
      frame.format == PixelFormat::kNv12 || frame.format == PixelFormat::kNv21 || frame.format == PixelFormat::kI420;
  if (frame.width % 2 != 0 || (half_height && frame.height % 2 != 0)) {
    return Status::Error(StatusCode::kInvalidArgument, "frame: %s needs an even width%s, got %" PRId32 "x%" PRId32,
                         format, half_height ? " and height" : "", frame.width, frame.height);
  }
  if (static_cast<int>(frame.encoding) > static_cast<int>(YuvEncoding::kBt709Full)) {
    return Status::Error(StatusCode::kInvalidArgument, "frame: unknown YUV encoding %d",
                         static_cast<int>(frame.encoding));
  }
  const Plane& c0 = frame.chroma[0];
  const Plane& c1 = frame.chroma[1];
  switch (frame.format) {
    case PixelFormat::kNv12:
    case PixelFormat::kNv21:
      return CheckPlane("chroma[0] (the interleaved chroma plane)", c0.data, c0.size_bytes, c0.stride_bytes,
                        frame.width, frame.height / 2);
    case PixelFormat::kI420:
      KESTREL_RETURN_IF_ERROR(CheckPlane("chroma[0] (the Cb plane)", c0.data, c0.size_bytes, c0.stride_bytes,
                                         frame.width / 2, frame.height / 2));
      return CheckPlane("chroma[1] (the Cr plane)", c1.data, c1.size_bytes, c1.stride_bytes, frame.width / 2,
                        frame.height / 2);
    case PixelFormat::kYuyv:
    case PixelFormat::kUyvy:
    case PixelFormat::kRgb888:
    case PixelFormat::kBgr888:
    case PixelFormat::kGray8:
      break;
  }
  return Status::Ok();
}

Status CheckFrame(const Frame& frame) {
  if (static_cast<int>(frame.format) >= kPixelFormatCount) {
    return Status::Error(StatusCode::kInvalidArgument, "frame: unknown pixel format %d",
                         static_cast<int>(frame.format));
  }
  if (frame.width < 1 || frame.height < 1 || frame.width > kMaxImageSide || frame.height > kMaxImageSide) {
    return Status::Error(StatusCode::kInvalidArgument, "frame: size %" PRId32 "x%" PRId32 " outside 1..%" PRId32,
                         frame.width, frame.height, kMaxImageSide);
  }
  const bool planar =
      frame.format == PixelFormat::kNv12 || frame.format == PixelFormat::kNv21 || frame.format == PixelFormat::kI420;
  KESTREL_RETURN_IF_ERROR(CheckPlane(planar ? "pixels (the Y plane)" : "pixels", frame.pixels, frame.size_bytes,
                                     frame.stride_bytes, int64_t{frame.width} * BytesPerPixel(frame.format),
                                     frame.height));
  if (IsYuv(frame.format)) return CheckChroma(frame);
  return Status::Ok();
}

Status CheckResample(ResampleFilter resample) {
  switch (resample) {
    case ResampleFilter::kBilinear:
    case ResampleFilter::kAreaWhenReducing:
      return Status::Ok();
  }
  return Status::Error(StatusCode::kInvalidArgument, "input transform: unknown resample filter %d",
                       static_cast<int>(resample));
}

Status CheckTransform(const InputTransform& transform) {
  if (transform.width < 1 || transform.height < 1 || transform.width > kMaxImageSide ||
      transform.height > kMaxImageSide) {
    return Status::Error(StatusCode::kInvalidArgument,
                         "input transform: size %" PRId32 "x%" PRId32 " outside 1..%" PRId32, transform.width,
                         transform.height, kMaxImageSide);
  }
  if (transform.order != ChannelOrder::kRgb && transform.order != ChannelOrder::kBgr &&
      transform.order != ChannelOrder::kGray) {
    return Status::Error(StatusCode::kInvalidArgument, "input transform: unknown channel order %d",
                         static_cast<int>(transform.order));
  }
  KESTREL_RETURN_IF_ERROR(CheckResample(transform.resample));
  if (transform.mode == ResizeMode::kCenterCrop) {
    const int32_t shorter = transform.width < transform.height ? transform.width : transform.height;
    if (transform.resize_shorter_side < shorter || transform.resize_shorter_side > kMaxImageSide) {
      return Status::Error(StatusCode::kInvalidArgument,
                           "input transform: resize_shorter_side %" PRId32 " must lie in %" PRId32 "..%" PRId32
                           " for a %" PRId32 "x%" PRId32 " crop",
                           transform.resize_shorter_side, shorter, kMaxImageSide, transform.width, transform.height);
    }
  } else if (transform.mode != ResizeMode::kWholeView) {
    return Status::Error(StatusCode::kInvalidArgument, "input transform: unknown resize mode %d",
                         static_cast<int>(transform.mode));
  }
  return Status::Ok();
}

// One frame's resampling, cut into tasks of whole output rows.
struct ResampleJob {
  const Frame* frame = nullptr;
  const InputTransform* transform = nullptr;
  ChannelSource source;
  int32_t crop_x = 0, crop_y = 0;
  int32_t resized_width = 0, resized_height = 0;
  int8_t* out = nullptr;
  int32_t row_parts = 1;
  // The area path only (steps 2' and 4').
  AxisWeights columns{false, 0, 0}, rows{false, 0, 0};
  uint64_t normalizer = 0;  // N
};

// Step 4 after P: the channel's folded normalisation, rounded and clamped to int8.
template <int kChannels>
class OutputQuantizer {
 public:
  explicit OutputQuantizer(const InputTransform& transform) {
    for (int c = 0; c < kChannels; ++c) {
      multiplier_[c] = transform.pixel_multiplier_q16[c];
      offset_[c] = int64_t{transform.pixel_offset_q16[c]} * (int64_t{1} << kPixelFractionBits);
    }
  }
  // P (Q22) of channel c.
  int8_t operator()(int64_t p, int c) const {
    const int64_t q = RoundingDivideByPowerOfTwo(p * multiplier_[c] + offset_[c], kTotalShift);
    return static_cast<int8_t>(q < -128 ? -128 : (q > 127 ? 127 : q));
  }

 private:
  int64_t multiplier_[kChannels];
  int64_t offset_[kChannels];
};

// Output columns whose taps a task computes at a time (on the stack), for all its rows.
constexpr int32_t kColumnChunk = 256;
// Below this many output values a frame is resampled on the calling thread. A value costs about
// 4 ns (the time of ~600 of the network's multiply-adds), so 2^12 of them are ~16 us of work, well
// above a fork and join of the worker pool (docs/results/benchmark, 2026-12-25).
constexpr int64_t kMinParallelValues = int64_t{1} << 12;

// Output rows of task `part` (steps 2 to 4 of preprocess.h), for kChannels output channels.
template <bool kLuma, int kChannels, class Reader>
void ResampleTask(void* context, int32_t part, int32_t /*thread*/) {
  const ResampleJob& job = *static_cast<const ResampleJob*>(context);
  const Frame& frame = *job.frame;
  const InputTransform& transform = *job.transform;
  const Reader reader(frame);
  uint8_t scratch[4][3];  // the four taps' RGB of a YUV frame
  const kernels::optimized::Range rows = kernels::optimized::PartOf(transform.height, job.row_parts, part);
  const OutputQuantizer<kChannels> quantize(transform);
  Tap columns[kColumnChunk];
  for (int32_t x_begin = 0; x_begin < transform.width; x_begin += kColumnChunk) {
    const int32_t x_count = transform.width - x_begin < kColumnChunk ? transform.width - x_begin : kColumnChunk;
    for (int32_t i = 0; i < x_count; ++i) {
      columns[i] = ComputeTap(x_begin + i, job.crop_x, frame.width, job.resized_width);
    }
    for (int32_t y = int32_t(rows.begin); y < int32_t(rows.end); ++y) {
      const Tap ty = ComputeTap(y, job.crop_y, frame.height, job.resized_height);
      const typename Reader::Row row0 = reader.RowAt(ty.first);
      const typename Reader::Row row1 = reader.RowAt(ty.second);
      const int32_t wy1 = ty.weight_second;
      const int32_t wy0 = kWeightOne - wy1;
      int8_t* dst = job.out + (int64_t{y} * transform.width + x_begin) * kChannels;
      for (int32_t i = 0; i < x_count; ++i, dst += kChannels) {
        const Tap& tx = columns[i];
        const int32_t wx1 = tx.weight_second;
        const int32_t wx0 = kWeightOne - wx1;
        const uint8_t* p00 = reader.Pixel(row0, tx.first, scratch[0]);
        const uint8_t* p01 = reader.Pixel(row0, tx.second, scratch[1]);
        const uint8_t* p10 = reader.Pixel(row1, tx.first, scratch[2]);
        const uint8_t* p11 = reader.Pixel(row1, tx.second, scratch[3]);
        for (int c = 0; c < kChannels; ++c) {
          const int32_t top = Sample<kLuma>(p00, job.source, c) * wx0 + Sample<kLuma>(p01, job.source, c) * wx1;
          const int32_t bottom = Sample<kLuma>(p10, job.source, c) * wx0 + Sample<kLuma>(p11, job.source, c) * wx1;
          const int64_t p = int64_t{top} * wy0 + int64_t{bottom} * wy1;  // Q22
          dst[c] = quantize(p, c);
        }
      }
    }
  }
}

// Output columns a task of the area path takes at a time, and source pixels its column buffer
// holds: the taps, the buffer and the output values' sums stay on the stack
// (32 * 16 + 128 * 3 * 4 + 32 * 3 * 8 = 2816 bytes).
constexpr int32_t kAreaColumnChunk = 32;
constexpr int32_t kAreaSpanPixels = 128;
// Below this many source samples read, a frame takes the area path on the calling thread.
constexpr int64_t kMinParallelSamples = int64_t{1} << 18;

// Step 4' along y for source pixels [begin, end) of the rows `rows`: the sum of each pixel value
// over the rows, weighted (the rows between first and last added, then multiplied by `middle`
// once), kValues values per pixel (the frame's bytes, or Y for luma) into `out`; each at most
// 255 * Ty < 2^23.
template <bool kLuma, int kBytes, class Reader>
void SumColumns(const Reader& reader, const BoxTap& rows, uint32_t middle, int32_t begin, int32_t end,
                const ChannelSource& source, uint32_t* out) {
  constexpr int kValues = kLuma ? 1 : kBytes;
  const int32_t n = (end - begin) * kValues;
  uint8_t scratch[kAreaSpanPixels * 3];  // a YUV frame's row piece as RGB888
  auto value = [&](const uint8_t* p, int32_t i) {
    return kLuma ? uint32_t(Sample<true>(p + i * kBytes, source, 0)) : uint32_t(p[i]);
  };
  for (int32_t i = 0; i < n; ++i) out[i] = 0;
  for (int32_t r = rows.first + 1; r < rows.last; ++r) {
    const uint8_t* p = reader.Span(r, begin, end, scratch);
    for (int32_t i = 0; i < n; ++i) out[i] += value(p, i);
  }
  for (int32_t i = 0; i < n; ++i) out[i] *= middle;
  const uint8_t* first = reader.Span(rows.first, begin, end, scratch);
  for (int32_t i = 0; i < n; ++i) out[i] += rows.weight_first * value(first, i);
  const uint8_t* last = reader.Span(rows.last, begin, end, scratch);
  for (int32_t i = 0; i < n; ++i) out[i] += rows.weight_last * value(last, i);
}

// Output rows `rows` and columns [x_begin, x_begin + x_count) on the area path: per output row,
// the column sums of its source rows (SumColumns) for up to kAreaSpanPixels source pixels at a
// time, weighted along x into the output values' sums V, then normalised to P and quantized as in
// step 4.
template <bool kLuma, int kChannels, int kBytes, class Reader>
void AreaColumns(const ResampleJob& job, const kernels::optimized::Range& rows, int32_t x_begin, int32_t x_count) {
  constexpr int kValues = kLuma ? 1 : kBytes;
  const Frame& frame = *job.frame;
  const Reader reader(frame);
  const OutputQuantizer<kChannels> quantize(*job.transform);
  BoxTap columns[kAreaColumnChunk];
  uint32_t column_sums[kAreaSpanPixels * kValues];
  uint64_t sums[kAreaColumnChunk * kChannels];
  for (int32_t i = 0; i < x_count; ++i) {
    columns[i] = ComputeBoxTap(x_begin + i, job.crop_x, frame.width, job.resized_width, job.columns);
  }
  int value_of[kChannels];  // where channel c sits among a pixel's kValues
  for (int c = 0; c < kChannels; ++c) value_of[c] = kLuma ? 0 : job.source.index[c];
  const int32_t span_end = columns[x_count - 1].last + 1;
  const uint32_t middle = job.columns.middle;
  for (int32_t y = int32_t(rows.begin); y < int32_t(rows.end); ++y) {
    const BoxTap ty = ComputeBoxTap(y, job.crop_y, frame.height, job.resized_height, job.rows);
    for (int32_t i = 0; i < x_count * kChannels; ++i) sums[i] = 0;
    int32_t x_first = 0;  // the first column not finished by the pieces before
    for (int32_t begin = columns[0].first; begin < span_end; begin += kAreaSpanPixels) {
      const int32_t end = span_end - begin < kAreaSpanPixels ? span_end : begin + kAreaSpanPixels;
      SumColumns<kLuma, kBytes>(reader, ty, job.rows.middle, begin, end, job.source, column_sums);
      for (int32_t x = x_first; x < x_count && columns[x].first < end; ++x) {
        const BoxTap& tap = columns[x];
        uint32_t between[kChannels] = {};  // at most 255 * Ty * kAreaSpanPixels < 2^30
        const int32_t lo = tap.first + 1 > begin ? tap.first + 1 : begin;
        const int32_t hi = tap.last < end ? tap.last : end;
        for (int32_t i = lo; i < hi; ++i) {
          for (int c = 0; c < kChannels; ++c) between[c] += column_sums[(i - begin) * kValues + value_of[c]];
        }
        uint64_t* v = sums + x * kChannels;
        for (int c = 0; c < kChannels; ++c) {
          v[c] += uint64_t{between[c]} * middle;
          if (tap.first >= begin)
            v[c] += uint64_t{column_sums[(tap.first - begin) * kValues + value_of[c]]} * tap.weight_first;
          if (tap.last < end)
            v[c] += uint64_t{column_sums[(tap.last - begin) * kValues + value_of[c]]} * tap.weight_last;
        }
      }
      while (x_first < x_count && columns[x_first].last < end) ++x_first;
    }
    int8_t* dst = job.out + (int64_t{y} * job.transform->width + x_begin) * kChannels;
    for (int32_t i = 0; i < x_count * kChannels; i += kChannels) {
      for (int c = 0; c < kChannels; ++c) {
        const int64_t p = int64_t((sums[i + c] * job.normalizer + (uint64_t{1} << 31)) >> 32);  // Q22
        dst[i + c] = quantize(p, c);
      }
    }
  }
}

// Output rows of task `part` on the area path (steps 2', 3 and 4' of preprocess.h), a chunk of
// columns at a time.
template <bool kLuma, int kChannels, int kBytes, class Reader>
void AreaTask(void* context, int32_t part, int32_t /*thread*/) {
  const ResampleJob& job = *static_cast<const ResampleJob*>(context);
  const int32_t width = job.transform->width;
  const kernels::optimized::Range rows = kernels::optimized::PartOf(job.transform->height, job.row_parts, part);
  for (int32_t x_begin = 0; x_begin < width; x_begin += kAreaColumnChunk) {
    AreaColumns<kLuma, kChannels, kBytes, Reader>(
        job, rows, x_begin, width - x_begin < kAreaColumnChunk ? width - x_begin : kAreaColumnChunk);
  }
}

}  // namespace

int BytesPerPixel(PixelFormat format) {
  switch (format) {
    case PixelFormat::kRgb888:
    case PixelFormat::kBgr888:
      return 3;
    case PixelFormat::kYuyv:
    case PixelFormat::kUyvy:
      return 2;
    case PixelFormat::kGray8:
    case PixelFormat::kNv12:
    case PixelFormat::kNv21:
    case PixelFormat::kI420:
      return 1;
  }
  return 1;
}

bool IsYuv(PixelFormat format) {
  switch (format) {
    case PixelFormat::kRgb888:
    case PixelFormat::kBgr888:
    case PixelFormat::kGray8:
      return false;
    case PixelFormat::kNv12:
    case PixelFormat::kNv21:
    case PixelFormat::kI420:
    case PixelFormat::kYuyv:
    case PixelFormat::kUyvy:
      return true;
  }
  return false;
}

const char* FormatName(PixelFormat format) {
  switch (format) {
    case PixelFormat::kRgb888:
      return "RGB888";
    case PixelFormat::kBgr888:
      return "BGR888";
    case PixelFormat::kGray8:
      return "GRAY8";
    case PixelFormat::kNv12:
      return "NV12";
    case PixelFormat::kNv21:
      return "NV21";
    case PixelFormat::kI420:
      return "I420";
    case PixelFormat::kYuyv:
      return "YUYV";
    case PixelFormat::kUyvy:
      return "UYVY";
  }
  return "unknown";
}

void YuvToRgb(uint8_t y, uint8_t cb, uint8_t cr, YuvEncoding encoding, uint8_t rgb[3]) {
  ConvertYuv(y, cb, cr, CoefficientsOf(encoding), rgb);
}

Status ResizedSize(const Frame& frame, const InputTransform& transform, int32_t* resized_width,
                   int32_t* resized_height) {
  KESTREL_RETURN_IF_ERROR(CheckTransform(transform));
  if (transform.mode == ResizeMode::kWholeView) {
    *resized_width = transform.width;
    *resized_height = transform.height;
    return Status::Ok();
  }
  if (frame.width < 1 || frame.height < 1) {
    return Status::Error(StatusCode::kInvalidArgument, "frame: size %" PRId32 "x%" PRId32 " is empty", frame.width,
                         frame.height);
  }
  const int64_t s = transform.resize_shorter_side;
  const bool landscape = frame.width > frame.height;
  const int64_t shorter = landscape ? frame.height : frame.width;
  const int64_t longer = landscape ? frame.width : frame.height;
  const int64_t scaled_longer = (2 * longer * s + shorter) / (2 * shorter);  // round half up
  if (scaled_longer > kMaxImageSide) {
    return Status::Error(StatusCode::kInvalidArgument,
                         "frame %" PRId32 "x%" PRId32 " resized to shorter side %lld is too long", frame.width,
                         frame.height, static_cast<long long>(s));
  }
  *resized_width = static_cast<int32_t>(landscape ? scaled_longer : s);
  *resized_height = static_cast<int32_t>(landscape ? s : scaled_longer);
  return Status::Ok();
}

Status Preprocess(const Frame& frame, const InputTransform& transform, CropOffset crop, int8_t* out, size_t out_size,
                  WorkerPool* workers) {
  KESTREL_RETURN_IF_ERROR(CheckFrame(frame));
  int32_t resized_width = 0;
  int32_t resized_height = 0;
  KESTREL_RETURN_IF_ERROR(ResizedSize(frame, transform, &resized_width, &resized_height));
  const int channels = OutputChannels(transform);
  const size_t needed = size_t(transform.width) * size_t(transform.height) * size_t(channels);
  if (out == nullptr || out_size < needed) {
    return Status::Error(StatusCode::kInvalidArgument,
                         "preprocess: output holds %zu bytes, %" PRId32 "x%" PRId32 "x%d needs %zu",
                         out == nullptr ? size_t{0} : out_size, transform.height, transform.width, channels, needed);
  }

  int32_t crop_x = 0;
  int32_t crop_y = 0;
  if (transform.mode == ResizeMode::kCenterCrop) {
    crop_x = crop.x == CropOffset::kCentred ? (resized_width - transform.width) / 2 : crop.x;
    crop_y = crop.y == CropOffset::kCentred ? (resized_height - transform.height) / 2 : crop.y;
    if (crop_x < 0 || crop_y < 0 || crop_x > resized_width - transform.width ||
        crop_y > resized_height - transform.height) {
      return Status::Error(StatusCode::kInvalidArgument,
                           "preprocess: crop at (%" PRId32 ", %" PRId32 ") of size %" PRId32 "x%" PRId32
                           " leaves the %" PRId32 "x%" PRId32 " resized frame",
                           crop_x, crop_y, transform.width, transform.height, resized_width, resized_height);
    }
  }

  ResampleJob job;
  job.frame = &frame;
  job.transform = &transform;
  const bool yuv = IsYuv(frame.format);
  job.source = SourceOf(yuv ? PixelFormat::kRgb888 : frame.format, transform.order);
  job.crop_x = crop_x;
  job.crop_y = crop_y;
  job.resized_width = resized_width;
  job.resized_height = resized_height;
  job.out = out;
  job.columns = AxisWeightsOf(transform.resample, frame.width, resized_width);
  job.rows = AxisWeightsOf(transform.resample, frame.height, resized_height);
  const bool area = job.columns.area || job.rows.area;
  const int64_t values = int64_t{transform.width} * transform.height * channels;
  const bool luma = transform.order == ChannelOrder::kGray && frame.format != PixelFormat::kGray8;
  WorkerPool::Task task = nullptr;
  if (yuv) {
    task = luma ? &ResampleTask<true, 1, YuvReader> : &ResampleTask<false, 3, YuvReader>;
  } else {
    task = luma ? &ResampleTask<true, 1, PackedReader>
                : (channels == 3 ? &ResampleTask<false, 3, PackedReader> : &ResampleTask<false, 1, PackedReader>);
  }
  bool parallel = values >= kMinParallelValues;
  if (area) {
    const uint64_t d = uint64_t{job.columns.total} * job.rows.total;
    job.normalizer = ((uint64_t{1} << 55) + d) / (2 * d);
    const bool gray_frame = frame.format == PixelFormat::kGray8;
    if (yuv) {
      task = luma ? &AreaTask<true, 1, 3, YuvReader> : &AreaTask<false, 3, 3, YuvReader>;
    } else {
      task = luma ? &AreaTask<true, 1, 3, PackedReader>
                  : (channels == 1
                         ? &AreaTask<false, 1, 1, PackedReader>
                         : (gray_frame ? &AreaTask<false, 3, 1, PackedReader> : &AreaTask<false, 3, 3, PackedReader>));
    }
    parallel = int64_t{frame.width} * frame.height * channels >= kMinParallelSamples;
  }
  if (workers != nullptr && workers->thread_count() > 1 && parallel) {
    const int32_t wanted = workers->thread_count() * kernels::optimized::kTasksPerThread;
    job.row_parts = transform.height < wanted ? transform.height : wanted;
  }
  kernels::optimized::RunTasks(workers, job.row_parts, task, &job);
  return Status::Ok();
}

bool FoldPixelNormalisation(float mean, float std_dev, float scale, int32_t zero_point, int32_t* multiplier_q16,
                            int32_t* offset_q16) {
  const double per_unit = 1.0 / (double(std_dev) * double(scale));  // q per unit of n
  if (!(double(std_dev) * double(scale) > 0) || !std::isfinite(per_unit) || !std::isfinite(mean)) return false;
  const double multiplier = std::round(65536.0 * per_unit / 255.0);
  const double offset = std::round(65536.0 * (double(zero_point) - double(mean) * per_unit));
  constexpr double kLimit = 2147483647.0;
  if (!(std::fabs(multiplier) <= kLimit) || !(std::fabs(offset) <= kLimit)) return false;
  *multiplier_q16 = static_cast<int32_t>(multiplier);
  *offset_q16 = static_cast<int32_t>(offset);
  return true;
}

}  // namespace kestrel
