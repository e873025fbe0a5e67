// Integer preprocessing: a camera frame of any size, stride and pixel format becomes the int8
// model input. The trainer calls this same function, so what the network sees in training and
// onboard is identical to the bit.
//
// The arithmetic (docs/integer-arithmetic.md, "Preprocessing"):
//  1. Resized size (Wr, Hr): WHOLE_VIEW uses the input size (aspect ratio not kept). CENTER_CROP
//     scales the shorter side to `resize_shorter_side` S and the longer one to
//     round_half_up(long * S / short); the crop window starts at `crop` or, when that is
//     kCentred, at ((Wr - W) / 2, (Hr - H) / 2) rounded down.
//  2. Source coordinate of output column x (half-pixel centres, as OpenCV and PyTorch):
//       u = floor((2 * (x + crop_x) + 1) * Ws * 2^15 / Wr) - 2^15          (Q16)
//     u < 0 becomes 0; x0 = u >> 16, x1 = x0 + 1, weight of x1 a = ((u & 0xFFFF) + 16) >> 5 (Q11);
//     past the last column x0 = x1 = Ws - 1 and a = 0. Rows likewise.
//  3. Colour: GRAY networks take Y = (77 R + 150 G + 29 B + 128) >> 8 of each source pixel;
//     gray frames feed all three channels of a colour network. A YUV frame (NV12, NV21, I420,
//     YUYV, UYVY) is first an RGB888 frame, pixel by pixel: pixel (x, y) takes its luma sample
//     and the chroma samples (Cb, Cr) of its 2x2 (4:2:0) or 2x1 (4:2:2) block, no chroma
//     interpolation, and
//       R = clamp((cy (Y - y0) + crv (Cr - 128) + 2^15) >> 16, 0, 255)
//       G = clamp((cy (Y - y0) - cgu (Cb - 128) - cgv (Cr - 128) + 2^15) >> 16, 0, 255)
//       B = clamp((cy (Y - y0) + cbu (Cb - 128) + 2^15) >> 16, 0, 255)
//     (>> an arithmetic shift, i.e. floor), with the Q16 constants of Frame::encoding:
//                       y0   cy     crv     cgu    cgv    cbu
//       BT.601 limited  16   76309  104597  25675  53279  132201
//       BT.601 full      0   65536   91881  22553  46802  116130
//       BT.709 limited  16   76309  117489  13975  34925  138438
//       BT.709 full      0   65536  103206  12276  30679  121609
//     (round(2^16 c) of cy = 255/219 (limited) or 1 (full), crv = s 2 (1 - Kr),
//     cgu = s 2 Kb (1 - Kb) / Kg, cgv = s 2 Kr (1 - Kr) / Kg, cbu = s 2 (1 - Kb), s = 255/224
//     (limited) or 1 (full); Kr, Kb = 0.299, 0.114 (BT.601) or 0.2126, 0.0722 (BT.709)). Then
//     steps 2 to 4 treat it as that RGB888 frame: the bytes equal those of converting the frame
//     to RGB888 with this rule and preprocessing that.
//  4. P = sum of the four taps p * wx * wy (Q22), then per channel c
//       q = clamp(RoundHalfAwayFromZero((P * pixel_multiplier_q16[c] + pixel_offset_q16[c] * 2^22) / 2^38),
//                 -128, 127).
//
// ResampleFilter::kAreaWhenReducing replaces step 2 and P of step 4 on every axis that the frame
// reduces by more than 2 (Ws > 2 Wr; rows: Hs > 2 Hr), and leaves the other axes bilinear:
//  2'. Box taps of output column x, k = x + crop_x: the resized pixel k covers source columns
//      [k Ws / Wr, (k + 1) Ws / Wr). First column i0 = floor(k Ws / Wr), last
//      i1 = floor(((k + 1) Ws - 1) / Wr); column i gets the exact overlap in units of 1 / Wr pixel,
//      w_i = min((i + 1) Wr, (k + 1) Ws) - max(i Wr, k Ws): (i0 + 1) Wr - k Ws for i0,
//      (k + 1) Ws - i1 Wr for i1, Wr for the columns between. The weights sum to T = Ws.
//      A bilinear axis has the taps x0, x1 of step 2 with weights 2048 - a, a (T = 2048).
//  4'. V = sum over the taps of p * wx * wy, p of step 3 (exact; V <= 255 Tx Ty < 2^38), D = Tx Ty,
//      N = floor((2^55 + D) / (2 D)) (round(2^54 / D); 9 <= D < 2^30, so 2^24 < N < 2^51),
//      P = floor((V N + 2^31) / 2^32) (Q22, at most 255 * 2^22 + 33; V N < 2^62), then q as in step 4.
//      With no axis reducing by more than 2, D = 2^22, N = 2^32 and P is step 4's P: the bytes
//      are the bilinear rule's.
#ifndef KESTREL_PREPROCESS_H_
#define KESTREL_PREPROCESS_H_

#include <cstddef>
#include <cstdint>

#include "kestrel/status.h"
#include "kestrel/worker_pool.h"

namespace kestrel {

// The values are those of the frame stream's pixel_format (docs/frame-stream.md) and the C API's
// kestrel_pixel_format; they are never renumbered.
enum class PixelFormat : uint8_t {
  kRgb888 = 0,
  kBgr888 = 1,
  kGray8 = 2,
  kNv12 = 3,  // Y plane, then a half-height plane of interleaved Cb Cr pairs (4:2:0)
  kNv21 = 4,  // as NV12 with Cr Cb pairs
  kI420 = 5,  // Y plane, then half-width, half-height Cb (U) and Cr (V) planes (4:2:0)
  kYuyv = 6,  // one plane, Y0 Cb Y1 Cr per two pixels (4:2:2; also called YUY2)
  kUyvy = 7,  // one plane, Cb Y0 Cr Y1 per two pixels (4:2:2)
};
constexpr int kPixelFormatCount = 8;
const char* FormatName(PixelFormat format);  // "RGB888", "NV12", ...; "unknown" outside the enum

// The colour matrix and range of a YUV frame (ignored for RGB888, BGR888 and GRAY8).
enum class YuvEncoding : uint8_t { kBt601Limited = 0, kBt601Full = 1, kBt709Limited = 2, kBt709Full = 3 };

// A plane of a planar frame: row r starts at data + r * stride_bytes.
struct Plane {
  const uint8_t* data = nullptr;
  size_t size_bytes = 0;
  int32_t stride_bytes = 0;
};

// A camera frame as the driver hands it over. Row r of the first plane (the pixels of RGB888,
// BGR888, GRAY8, YUYV and UYVY; the Y plane of NV12, NV21 and I420) starts at
// pixels + r * stride_bytes; the buffer holds at least stride_bytes * (height - 1) +
// width * BytesPerPixel(format) bytes, and size_bytes says how many there are so the function
// can check. NV12 and NV21 put their chroma plane ((height / 2) rows of width bytes) in
// chroma[0]; I420 its Cb plane in chroma[0] and its Cr plane in chroma[1] ((height / 2) rows of
// width / 2 bytes each); each plane has its own stride. The 4:2:0 formats need an even width and
// height, the 4:2:2 ones an even width.
struct Frame {
  const uint8_t* pixels = nullptr;
  size_t size_bytes = 0;
  int32_t width = 0;
  int32_t height = 0;
  int32_t stride_bytes = 0;
  PixelFormat format = PixelFormat::kRgb888;
  Plane chroma[2] = {};
  YuvEncoding encoding = YuvEncoding::kBt601Limited;
};

// Bytes per pixel of the first plane: 3 (RGB888, BGR888), 2 (YUYV, UYVY), 1 (the others).
int BytesPerPixel(PixelFormat format);
bool IsYuv(PixelFormat format);

// Step 3's YUV rule for one pixel: rgb[0..2] = R, G, B (the one implementation, which
// Preprocess and the tools use).
void YuvToRgb(uint8_t y, uint8_t cb, uint8_t cr, YuvEncoding encoding, uint8_t rgb[3]);

enum class ChannelOrder : uint8_t { kRgb, kBgr, kGray };
enum class ResizeMode : uint8_t { kWholeView, kCenterCrop };
// kBilinear: steps 2 and 4 on both axes (the rule of every model before the choice existed).
// kAreaWhenReducing: box averaging (steps 2' and 4') on each axis reduced by more than 2.
enum class ResampleFilter : uint8_t { kBilinear, kAreaWhenReducing };

// Everything preprocessing needs; the runtime fills it from the model's InputSpec and the
// trainer from its configuration.
struct InputTransform {
  int32_t width = 0;  // network input
  int32_t height = 0;
  ChannelOrder order = ChannelOrder::kRgb;
  ResizeMode mode = ResizeMode::kWholeView;
  int32_t resize_shorter_side = 0;  // kCenterCrop only
  ResampleFilter resample = ResampleFilter::kBilinear;
  int32_t pixel_multiplier_q16[3] = {0, 0, 0};
  int32_t pixel_offset_q16[3] = {0, 0, 0};
};

inline int OutputChannels(const InputTransform& transform) { return transform.order == ChannelOrder::kGray ? 1 : 3; }

// One channel's pixel_multiplier_q16 and pixel_offset_q16: the normalisation n = (p / 255 - mean)
// / std_dev and the input quantization q = n / scale + zero_point folded into one affine map of
// the 8-bit pixel p, rounded half away from zero. The trainer computes the values it exports with
// it and the verifier recomputes them from the mean, std and input quantization stored beside
// them. False when std_dev * scale is not positive and finite, or a value does not fit int32.
bool FoldPixelNormalisation(float mean, float std_dev, float scale, int32_t zero_point, int32_t* multiplier_q16,
                            int32_t* offset_q16);

// Where the crop window starts in the resized image (kCenterCrop); the trainer passes random
// offsets for its random crops.
struct CropOffset {
  static constexpr int32_t kCentred = -1;
  int32_t x = kCentred;
  int32_t y = kCentred;
};

// Largest frame or input side accepted: keeps every intermediate inside int64.
constexpr int32_t kMaxImageSide = 32767;

// Size of the image the crop is taken from (the input size itself for kWholeView).
Status ResizedSize(const Frame& frame, const InputTransform& transform, int32_t* resized_width,
                   int32_t* resized_height);

// Writes height * width * OutputChannels(transform) int8 values, NHWC, into `out`. With
// `workers`, tasks of output rows run on its threads; every value is computed the same way
// whichever thread computes it, so the bytes do not depend on the thread count.
Status Preprocess(const Frame& frame, const InputTransform& transform, CropOffset crop, int8_t* out, size_t out_size,
                  WorkerPool* workers = nullptr);

}  // namespace kestrel

#endif  // KESTREL_PREPROCESS_H_
