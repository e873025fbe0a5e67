// YUV camera frames (NV12, NV21, I420, YUYV, UYVY): the conversion against the documented
// formula and its derivation from the standards' constants, each layout against the RGB888 frame
// its conversion makes (bilinear and area paths, every thread count, padded strides), the same
// picture fed as RGB and as each YUV format, and the frame checks.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <random>
#include <string>
#include <vector>

#include "kestrel/preprocess.h"
#include "tests/runtime/input_transform_for_test.h"
#include "tools/host/thread_pool.h"

namespace kestrel {
namespace {

const PixelFormat kYuvFormats[] = {PixelFormat::kNv12, PixelFormat::kNv21, PixelFormat::kI420, PixelFormat::kYuyv,
                                   PixelFormat::kUyvy};
const YuvEncoding kEncodings[] = {YuvEncoding::kBt601Limited, YuvEncoding::kBt601Full, YuvEncoding::kBt709Limited,
                                  YuvEncoding::kBt709Full};

// The standards' constants: Kr, Kb and whether the range is limited (16..235, 16..240).
struct Standard {
  double kr, kb;
  bool limited;
};

Standard StandardOf(YuvEncoding e) {
  const bool limited = e == YuvEncoding::kBt601Limited || e == YuvEncoding::kBt709Limited;
  const bool bt601 = e == YuvEncoding::kBt601Limited || e == YuvEncoding::kBt601Full;
  return bt601 ? Standard{0.299, 0.114, limited} : Standard{0.2126, 0.0722, limited};
}

// preprocess.h's rule with its Q16 constants derived here from Kr and Kb.
void ExpectedRgb(int y, int cb, int cr, YuvEncoding e, int rgb[3]) {
  const Standard s = StandardOf(e);
  const double kg = 1 - s.kr - s.kb;
  const double ys = s.limited ? 255.0 / 219 : 1.0, cs = s.limited ? 255.0 / 224 : 1.0;
  auto q16 = [](double c) { return int64_t(std::llround(c * 65536)); };
  const int64_t cy = q16(ys), crv = q16(cs * 2 * (1 - s.kr)), cgu = q16(cs * 2 * s.kb * (1 - s.kb) / kg),
                cgv = q16(cs * 2 * s.kr * (1 - s.kr) / kg), cbu = q16(cs * 2 * (1 - s.kb));
  const int64_t l = cy * (y - (s.limited ? 16 : 0)) + 32768;
  const int64_t v[3] = {l + crv * (cr - 128), l - cgu * (cb - 128) - cgv * (cr - 128), l + cbu * (cb - 128)};
  for (int c = 0; c < 3; ++c) {
    const int64_t f = v[c] >= 0 ? v[c] / 65536 : -((-v[c] + 65535) / 65536);  // floor
    rgb[c] = int(std::clamp<int64_t>(f, 0, 255));
  }
}

TEST(PreprocessYuv, ConversionIsTheDocumentedFormulaAndWithinOneLevelOfTheStandard) {
  int worst = 0;
  for (const YuvEncoding e : kEncodings) {
    const Standard s = StandardOf(e);
    const double kg = 1 - s.kr - s.kb;
    for (int y = 0; y < 256; ++y) {
      for (int cb = 0; cb < 256; cb += 3) {
        for (int cr = 0; cr < 256; cr += 3) {
          uint8_t got[3];
          YuvToRgb(uint8_t(y), uint8_t(cb), uint8_t(cr), e, got);
          int want[3];
          ExpectedRgb(y, cb, cr, e, want);
          ASSERT_EQ(got[0], want[0]) << y << " " << cb << " " << cr << " encoding " << int(e);
          ASSERT_EQ(got[1], want[1]) << y << " " << cb << " " << cr << " encoding " << int(e);
          ASSERT_EQ(got[2], want[2]) << y << " " << cb << " " << cr << " encoding " << int(e);
          // The real-valued inverse of the standard, rounded.
          const double ey = s.limited ? (y - 16) / 219.0 : y / 255.0;
          const double pb = (cb - 128) / (s.limited ? 224.0 : 255.0), pr = (cr - 128) / (s.limited ? 224.0 : 255.0);
          const double r = ey + 2 * (1 - s.kr) * pr, b = ey + 2 * (1 - s.kb) * pb;
          const double g = (ey - s.kr * r - s.kb * b) / kg;
          const double exact[3] = {r, g, b};
          for (int c = 0; c < 3; ++c) {
            const int ideal = int(std::lround(std::clamp(exact[c] * 255, 0.0, 255.0)));
            worst = std::max(worst, std::abs(ideal - int(got[c])));
          }
        }
      }
    }
  }
  EXPECT_LE(worst, 1);
}

// A YUV frame in its own buffers, with padded strides.
struct YuvFrame {
  std::vector<uint8_t> planes[3];
  Frame frame;
  // The samples as the test reads them: Y, Cb, Cr of pixel (x, y).
  int Luma(int x, int y) const;
  int Chroma(int x, int y, bool cr) const;
};

bool HalfHeight(PixelFormat f) { return f == PixelFormat::kNv12 || f == PixelFormat::kNv21 || f == PixelFormat::kI420; }

int YuvFrame::Luma(int x, int y) const {
  const uint8_t* row = frame.pixels + size_t(y) * frame.stride_bytes;
  if (frame.format == PixelFormat::kYuyv) return row[2 * x];
  if (frame.format == PixelFormat::kUyvy) return row[2 * x + 1];
  return row[x];
}

// Byte offset of the chroma of pixel (x, y) in its plane (ChromaPlane), as the format's
// definition places it.
size_t ChromaOffset(const Frame& f, int x, int y, bool cr) {
  const int cx = x / 2, cy = HalfHeight(f.format) ? y / 2 : y;
  if (f.format == PixelFormat::kNv12) return size_t(cy) * f.chroma[0].stride_bytes + 2 * cx + (cr ? 1 : 0);
  if (f.format == PixelFormat::kNv21) return size_t(cy) * f.chroma[0].stride_bytes + 2 * cx + (cr ? 0 : 1);
  if (f.format == PixelFormat::kI420) return size_t(cy) * f.chroma[cr ? 1 : 0].stride_bytes + cx;
  if (f.format == PixelFormat::kYuyv) return size_t(cy) * f.stride_bytes + 4 * cx + (cr ? 3 : 1);
  return size_t(cy) * f.stride_bytes + 4 * cx + (cr ? 2 : 0);  // UYVY
}

// Which of the frame's planes (0: pixels, 1: chroma[0], 2: chroma[1]) holds Cb or Cr.
int ChromaPlane(PixelFormat f, bool cr) {
  if (f == PixelFormat::kYuyv || f == PixelFormat::kUyvy) return 0;
  return f == PixelFormat::kI420 && cr ? 2 : 1;
}

int YuvFrame::Chroma(int x, int y, bool cr) const {
  return planes[ChromaPlane(frame.format, cr)][ChromaOffset(frame, x, y, cr)];
}

// Allocates the planes of a `format` frame (strides padded by `padding`, the last row unpadded).
YuvFrame AllocateYuv(PixelFormat format, int width, int height, int padding) {
  YuvFrame t;
  const bool packed = format == PixelFormat::kYuyv || format == PixelFormat::kUyvy;
  const int luma_row = packed ? 2 * width : width;
  const int chroma_rows = height / 2;
  const int chroma_row = format == PixelFormat::kI420 ? width / 2 : width;
  t.planes[0].resize(size_t(luma_row + padding) * (height - 1) + luma_row);
  const int planes = packed ? 1 : (format == PixelFormat::kI420 ? 3 : 2);
  for (int p = 1; p < planes; ++p) {
    t.planes[p].resize(size_t(chroma_row + padding + p) * (chroma_rows - 1) + chroma_row);
  }
  t.frame.pixels = t.planes[0].data();
  t.frame.size_bytes = t.planes[0].size();
  t.frame.width = width;
  t.frame.height = height;
  t.frame.stride_bytes = luma_row + padding;
  t.frame.format = format;
  for (int p = 1; p < planes; ++p) {
    t.frame.chroma[p - 1] = Plane{t.planes[p].data(), t.planes[p].size(), chroma_row + padding + p};
  }
  return t;
}

// Writes samples: luma(x, y) and chroma(block x, block y, cr) give the values.
template <class LumaFn, class ChromaFn>
void FillYuv(YuvFrame* t, LumaFn luma, ChromaFn chroma) {
  const Frame& f = t->frame;
  const bool half = HalfHeight(f.format);
  auto at = [&](int x, int y, bool cr) {  // where the chroma of pixel (x, y) lives
    return &t->planes[ChromaPlane(f.format, cr)][ChromaOffset(f, x, y, cr)];
  };
  const bool packed = f.format == PixelFormat::kYuyv || f.format == PixelFormat::kUyvy;
  for (int y = 0; y < f.height; ++y) {
    for (int x = 0; x < f.width; ++x) {
      uint8_t* row = t->planes[0].data() + size_t(y) * f.stride_bytes;
      const size_t index = packed ? size_t(2 * x + (f.format == PixelFormat::kUyvy ? 1 : 0)) : size_t(x);
      row[index] = luma(x, y);
      if (x % 2 == 0 && (!half || y % 2 == 0)) {
        *at(x, y, false) = chroma(x / 2, half ? y / 2 : y, false);
        *at(x, y, true) = chroma(x / 2, half ? y / 2 : y, true);
      }
    }
  }
}

// The RGB888 frame the documented rule makes of `t`.
std::vector<uint8_t> ConvertToRgb(const YuvFrame& t) {
  const Frame& f = t.frame;
  std::vector<uint8_t> rgb(size_t(f.width) * f.height * 3);
  for (int y = 0; y < f.height; ++y) {
    for (int x = 0; x < f.width; ++x) {
      int v[3];
      ExpectedRgb(t.Luma(x, y), t.Chroma(x, y, false), t.Chroma(x, y, true), f.encoding, v);
      for (int c = 0; c < 3; ++c) rgb[(size_t(y) * f.width + x) * 3 + c] = uint8_t(v[c]);
    }
  }
  return rgb;
}

Frame RgbFrame(const std::vector<uint8_t>& rgb, int width, int height) {
  return Frame{rgb.data(), rgb.size(), width, height, width * 3, PixelFormat::kRgb888};
}

// q = p - 128: one int8 step is one pixel level.
InputTransform MakeTransform(int width, int height, ChannelOrder order, ResizeMode mode, int shorter,
                             ResampleFilter resample) {
  return test_support::TransformWithFold(width, height, order, mode, shorter, resample, {65536, 65536, 65536},
                                         {-128 * 65536, -128 * 65536, -128 * 65536});
}

std::vector<int8_t> Preprocessed(const Frame& frame, const InputTransform& t, WorkerPool* pool) {
  std::vector<int8_t> out(size_t(t.width) * t.height * OutputChannels(t));
  const Status s = Preprocess(frame, t, CropOffset(), out.data(), out.size(), pool);
  EXPECT_TRUE(s.ok()) << s.message();
  return out;
}

TEST(PreprocessYuv, EachLayoutGivesTheBytesOfItsRgbConversion) {
  std::mt19937 rng(11);
  std::uniform_int_distribution<int> byte(0, 255);
  static host::ThreadPool three(3);
  WorkerPool* pools[] = {nullptr, &three};
  const InputTransform transforms[] = {
      MakeTransform(37, 29, ChannelOrder::kRgb, ResizeMode::kWholeView, 0, ResampleFilter::kBilinear),
      MakeTransform(20, 20, ChannelOrder::kBgr, ResizeMode::kCenterCrop, 24, ResampleFilter::kBilinear),
      MakeTransform(16, 12, ChannelOrder::kGray, ResizeMode::kWholeView, 0, ResampleFilter::kBilinear),
      MakeTransform(9, 7, ChannelOrder::kRgb, ResizeMode::kWholeView, 0, ResampleFilter::kAreaWhenReducing),
      MakeTransform(11, 11, ChannelOrder::kGray, ResizeMode::kCenterCrop, 13, ResampleFilter::kAreaWhenReducing),
      MakeTransform(120, 80, ChannelOrder::kBgr, ResizeMode::kWholeView, 0, ResampleFilter::kAreaWhenReducing),
  };
  int compared = 0;
  for (const PixelFormat format : kYuvFormats) {
    for (const YuvEncoding encoding : kEncodings) {
      const int width = 2 * std::uniform_int_distribution<int>(20, 160)(rng);
      const int height = 2 * std::uniform_int_distribution<int>(15, 100)(rng);
      YuvFrame t = AllocateYuv(format, width, height, int(encoding) * 3);
      t.frame.encoding = encoding;
      FillYuv(
          &t, [&](int, int) { return uint8_t(byte(rng)); }, [&](int, int, bool) { return uint8_t(byte(rng)); });
      const std::vector<uint8_t> rgb = ConvertToRgb(t);
      for (const InputTransform& transform : transforms) {
        const std::vector<int8_t> want = Preprocessed(RgbFrame(rgb, width, height), transform, nullptr);
        for (WorkerPool* pool : pools) {
          ASSERT_EQ(Preprocessed(t.frame, transform, pool), want)
              << FormatName(format) << " encoding " << int(encoding) << " " << width << "x" << height << " to "
              << transform.width << "x" << transform.height;
          ++compared;
        }
      }
    }
  }
  EXPECT_EQ(compared, 5 * 4 * 6 * 2);
}

// Two pictures with what a camera sees, 640x480. kBlockColour: colour constant over every 2x2
// block, detail and grain in luma only (added grey leaves Cb and Cr alone), so that subsampling
// loses nothing and what differs is the 8-bit YUV rounding and the conversion. kHardEdges: smooth
// shading, saturated tiles, a disc whose red/blue edge cuts through 2x2 blocks, and grain in every
// channel: what 4:2:0 and 4:2:2 cannot carry.
enum class PictureKind { kBlockColour, kHardEdges };

std::vector<uint8_t> Picture(int width, int height, PictureKind kind) {
  std::vector<uint8_t> rgb(size_t(width) * height * 3);
  std::mt19937 rng(5);
  std::normal_distribution<double> grain(0, 3);
  for (int y = 0; y < height; ++y) {
    for (int x = 0; x < width; ++x) {
      const bool blocks = kind == PictureKind::kBlockColour;
      const int bx = blocks ? x & ~1 : x, by = blocks ? y & ~1 : y;  // where the colour is taken
      double c[3] = {90 + 80 * std::sin(bx * 0.013) * std::cos(by * 0.021), 120 + 60 * std::cos((bx + by) * 0.008),
                     140 - 70 * std::sin(by * 0.017)};
      if ((bx / 64 + by / 48) % 3 == 0) c[0] = 200, c[1] = 40 + (bx % 64), c[2] = 50;  // saturated tiles
      if ((bx - 321) * (bx - 321) + (by - 241) * (by - 241) < 91 * 91) c[0] = 30, c[1] = 60, c[2] = 200;
      const double grey = blocks ? 12 * std::sin(x * 0.9) * std::cos(y * 1.3) + grain(rng) : 0;
      for (int k = 0; k < 3; ++k) {
        const double v = c[k] + (blocks ? grey : grain(rng));
        rgb[(size_t(y) * width + x) * 3 + k] = uint8_t(std::clamp(std::lround(v), 0L, 255L));
      }
    }
  }
  return rgb;
}

// The picture in `format`, BT.601 limited range: Y of each pixel, Cb and Cr averaged over its
// 2x2 (4:2:0) or 2x1 (4:2:2) block, all from the real-valued standard, rounded.
YuvFrame Encode(const std::vector<uint8_t>& rgb, int width, int height, PixelFormat format) {
  YuvFrame t = AllocateYuv(format, width, height, 16);
  const double kr = 0.299, kb = 0.114, kg = 1 - kr - kb;
  auto pixel = [&](int x, int y, int c) { return rgb[(size_t(y) * width + x) * 3 + c] / 255.0; };
  auto ey = [&](int x, int y) { return kr * pixel(x, y, 0) + kg * pixel(x, y, 1) + kb * pixel(x, y, 2); };
  const bool half = HalfHeight(format);
  FillYuv(
      &t, [&](int x, int y) { return uint8_t(std::lround(16 + 219 * ey(x, y))); },
      [&](int bx, int by, bool cr) {
        double sum = 0;
        int n = 0;
        for (int y = half ? 2 * by : by; y <= (half ? 2 * by + 1 : by); ++y) {
          for (int x = 2 * bx; x <= 2 * bx + 1; ++x, ++n) {
            sum += cr ? (pixel(x, y, 0) - ey(x, y)) / (2 * (1 - kr)) : (pixel(x, y, 2) - ey(x, y)) / (2 * (1 - kb));
          }
        }
        return uint8_t(std::clamp(std::lround(128 + 224 * sum / n), 0L, 255L));
      });
  return t;
}

TEST(PreprocessYuv, SamePictureAsRgbAndAsEachYuvFormat) {
  const int width = 640, height = 480;  // a 7-Scenes-sized frame
  const InputTransform transforms[] = {
      MakeTransform(224, 224, ChannelOrder::kRgb, ResizeMode::kCenterCrop, 256, ResampleFilter::kBilinear),
      MakeTransform(128, 96, ChannelOrder::kRgb, ResizeMode::kWholeView, 0, ResampleFilter::kAreaWhenReducing),
  };
  const char* transform_names[] = {"224x224 crop, bilinear", "128x96 whole, area"};
  for (const PictureKind kind : {PictureKind::kBlockColour, PictureKind::kHardEdges}) {
    const std::vector<uint8_t> rgb = Picture(width, height, kind);
    const char* picture = kind == PictureKind::kBlockColour ? "block colour" : "hard edges";
    for (int k = 0; k < 2; ++k) {
      const std::vector<int8_t> want = Preprocessed(RgbFrame(rgb, width, height), transforms[k], nullptr);
      for (const PixelFormat format : kYuvFormats) {
        const YuvFrame t = Encode(rgb, width, height, format);
        const std::vector<int8_t> got = Preprocessed(t.frame, transforms[k], nullptr);
        std::vector<int> d(got.size());
        double sum = 0;
        for (size_t i = 0; i < got.size(); ++i) sum += d[i] = std::abs(int(got[i]) - int(want[i]));
        std::sort(d.begin(), d.end());
        const int worst = d.back(), p999 = d[d.size() * 999 / 1000];
        const double mean = sum / double(d.size());
        std::printf("%-12s %-22s %-4s  |int8 YUV - int8 RGB|: largest %3d, 99.9%% %2d, mean %.3f\n", picture,
                    transform_names[k], FormatName(format), worst, p999, mean);
        const std::string where = std::string(picture) + ", " + transform_names[k] + ", " + FormatName(format);
        if (kind == PictureKind::kBlockColour) {
          EXPECT_LE(worst, 2) << where;  // the rounding of Y, Cb, Cr and of the conversion alone
        } else {
          EXPECT_LE(p999, 24) << where;
          EXPECT_LT(mean, 1.5) << where;
        }
      }
    }
  }
}

Status Check(const Frame& f) {
  int8_t out[3 * 4 * 4];
  InputTransform t = MakeTransform(4, 4, ChannelOrder::kRgb, ResizeMode::kWholeView, 0, ResampleFilter::kBilinear);
  return Preprocess(f, t, CropOffset(), out, sizeof(out));
}

void ExpectError(const Frame& f, const char* text) {
  const Status s = Check(f);
  EXPECT_FALSE(s.ok());
  EXPECT_NE(std::string(s.message()).find(text), std::string::npos) << s.message();
}

TEST(PreprocessYuv, ChecksEveryPlane) {
  YuvFrame nv12 = AllocateYuv(PixelFormat::kNv12, 8, 6, 0);
  EXPECT_TRUE(Check(nv12.frame).ok());
  Frame f = nv12.frame;
  f.width = 7;
  ExpectError(f, "NV12 needs an even width and height, got 7x6");
  f = nv12.frame;
  f.chroma[0].data = nullptr;
  ExpectError(f, "chroma[0] (the interleaved chroma plane) is null");
  f = nv12.frame;
  f.chroma[0].size_bytes -= 1;
  ExpectError(f, "chroma[0] (the interleaved chroma plane) of 3 rows of 8 bytes with stride 9 needs 26 bytes");
  f = nv12.frame;
  f.chroma[0].stride_bytes = 7;
  ExpectError(f, "chroma[0] (the interleaved chroma plane) stride 7 bytes is less than a row (8 bytes)");
  f = nv12.frame;
  f.encoding = static_cast<YuvEncoding>(9);
  ExpectError(f, "unknown YUV encoding 9");
  f = nv12.frame;
  f.format = static_cast<PixelFormat>(8);
  ExpectError(f, "unknown pixel format 8");

  YuvFrame i420 = AllocateYuv(PixelFormat::kI420, 8, 6, 0);
  f = i420.frame;
  f.chroma[1].size_bytes = 5;
  ExpectError(f, "chroma[1] (the Cr plane) of 3 rows of 4 bytes with stride 6 needs 16 bytes, buffer has 5");
  YuvFrame yuyv = AllocateYuv(PixelFormat::kYuyv, 8, 5, 0);  // 4:2:2: any height
  EXPECT_TRUE(Check(yuyv.frame).ok());
  f = yuyv.frame;
  f.size_bytes -= 1;
  ExpectError(f, "pixels of 5 rows of 16 bytes with stride 16 needs 80 bytes, buffer has 79");
}

}  // namespace
}  // namespace kestrel
