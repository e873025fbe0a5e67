// Preprocessing against an independent double-precision bilinear resize, plus exact cases.
#include "kestrel/preprocess.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <random>
#include <vector>

#include "tools/thread_pool/thread_pool.h"

namespace kestrel {
namespace {

struct TestFrame {
  std::vector<uint8_t> bytes;
  Frame frame;
};

TestFrame MakeFrame(int width, int height, int padding, PixelFormat format, std::mt19937& rng) {
  TestFrame t;
  const int bpp = BytesPerPixel(format);
  const int stride = width * bpp + padding;
  t.bytes.resize(size_t(stride) * (height - 1) + size_t(width) * bpp);
  std::uniform_int_distribution<int> byte(0, 255);
  for (auto& b : t.bytes) b = static_cast<uint8_t>(byte(rng));
  t.frame.pixels = t.bytes.data();
  t.frame.size_bytes = t.bytes.size();
  t.frame.width = width;
  t.frame.height = height;
  t.frame.stride_bytes = stride;
  t.frame.format = format;
  return t;
}

// The same mapping in doubles: half-pixel centres, edge clamping, exact weights.
double ReferenceSample(const Frame& f, ChannelOrder order, int c, double sx, double sy) {
  auto channel = [&](int x, int y) -> double {
    const uint8_t* p = f.pixels + size_t(y) * f.stride_bytes + size_t(x) * BytesPerPixel(f.format);
    if (f.format == PixelFormat::kGray8) return p[0];
    const bool rgb = f.format == PixelFormat::kRgb888;
    const double r = rgb ? p[0] : p[2], g = p[1], b = rgb ? p[2] : p[0];
    if (order == ChannelOrder::kGray) return std::floor((77 * r + 150 * g + 29 * b + 128) / 256);
    const double rgb_values[3] = {r, g, b};
    return order == ChannelOrder::kRgb ? rgb_values[c] : rgb_values[2 - c];
  };
  sx = std::max(sx, 0.0);
  sy = std::max(sy, 0.0);
  int x0 = int(std::floor(sx)), y0 = int(std::floor(sy));
  double ax = sx - x0, ay = sy - y0;
  int x1 = x0 + 1, y1 = y0 + 1;
  if (x0 >= f.width - 1) x0 = x1 = f.width - 1, ax = 0;
  if (y0 >= f.height - 1) y0 = y1 = f.height - 1, ay = 0;
  return (1 - ay) * ((1 - ax) * channel(x0, y0) + ax * channel(x1, y0)) +
         ay * ((1 - ax) * channel(x0, y1) + ax * channel(x1, y1));
}

InputTransform MakeTransform(int width, int height, ChannelOrder order, ResizeMode mode, int shorter) {
  InputTransform t;
  t.width = width;
  t.height = height;
  t.order = order;
  t.mode = mode;
  t.resize_shorter_side = shorter;
  // ImageNet-like folding: q = p * a + b with a about 0.9 and b about -120.
  const int32_t multipliers[3] = {58000, 61000, 60500};
  const int32_t offsets[3] = {-120 * 65536, -118 * 65536, -101 * 65536};
  for (int c = 0; c < 3; ++c) t.pixel_multiplier_q16[c] = multipliers[c], t.pixel_offset_q16[c] = offsets[c];
  return t;
}

TEST(Preprocess, MatchesDoubleReferenceWithinOneStep) {
  std::mt19937 rng(7);
  const PixelFormat formats[] = {PixelFormat::kRgb888, PixelFormat::kBgr888, PixelFormat::kGray8};
  const ChannelOrder orders[] = {ChannelOrder::kRgb, ChannelOrder::kBgr, ChannelOrder::kGray};
  int compared = 0;
  for (int trial = 0; trial < 60; ++trial) {
    std::uniform_int_distribution<int> side(1, 97);
    const PixelFormat format = formats[trial % 3];
    const ChannelOrder order = orders[(trial / 3) % 3];
    const bool crop = trial % 2 == 1;
    TestFrame tf = MakeFrame(side(rng), side(rng), trial % 5, format, rng);
    const int out_w = std::uniform_int_distribution<int>(1, 40)(rng);
    const int out_h = std::uniform_int_distribution<int>(1, 40)(rng);
    const int shorter = std::max(out_w, out_h) + trial % 9;
    InputTransform t =
        MakeTransform(out_w, out_h, order, crop ? ResizeMode::kCenterCrop : ResizeMode::kWholeView, shorter);
    int32_t rw = 0, rh = 0;
    ASSERT_TRUE(ResizedSize(tf.frame, t, &rw, &rh).ok());
    if (rw < out_w || rh < out_h) continue;  // crop larger than the resized frame: rejected below
    const int ch = OutputChannels(t);
    std::vector<int8_t> out(size_t(out_w) * out_h * ch);
    CropOffset offset;
    if (crop && trial % 4 == 1) offset = CropOffset{rw - out_w, 0};
    Status s = Preprocess(tf.frame, t, offset, out.data(), out.size());
    ASSERT_TRUE(s.ok()) << s.message();
    const int ox = crop ? (offset.x == CropOffset::kCentred ? (rw - out_w) / 2 : offset.x) : 0;
    const int oy = crop ? (offset.y == CropOffset::kCentred ? (rh - out_h) / 2 : offset.y) : 0;
    for (int y = 0; y < out_h; ++y) {
      for (int x = 0; x < out_w; ++x) {
        const double sx = (x + ox + 0.5) * tf.frame.width / rw - 0.5;
        const double sy = (y + oy + 0.5) * tf.frame.height / rh - 0.5;
        for (int c = 0; c < ch; ++c) {
          const double p = ReferenceSample(tf.frame, order, c, sx, sy);
          const double q = std::clamp(
              std::round(p * t.pixel_multiplier_q16[c] / 65536.0 + t.pixel_offset_q16[c] / 65536.0), -128.0, 127.0);
          ASSERT_LE(std::abs(q - out[(size_t(y) * out_w + x) * ch + c]), 1.0)
              << "trial " << trial << " at (" << x << ", " << y << ", " << c << ")";
          ++compared;
        }
      }
    }
  }
  EXPECT_GT(compared, 10000);
}

// Steps 2 to 4 of preprocess.h written out once more, value by value, with plain int64 and
// floor division: the implementation (tap tables, row tasks) must give exactly these bytes.
int8_t DocumentedValue(const Frame& f, const InputTransform& t, int crop_x, int crop_y, int rw, int rh, int x, int y,
                       int c) {
  struct Axis {
    int first, second, weight;
  };
  auto tap = [](int index, int crop, int source, int resized) {
    int64_t u = (2 * int64_t{index + crop} + 1) * source * 32768 / resized - 32768;
    u = std::max<int64_t>(u, 0);
    Axis a{int(u >> 16), int(u >> 16) + 1, int(((u & 0xFFFF) + 16) >> 5)};
    if (a.first >= source - 1) a = Axis{source - 1, source - 1, 0};
    return a;
  };
  const Axis ax = tap(x, crop_x, f.width, rw), ay = tap(y, crop_y, f.height, rh);
  auto channel = [&](int px, int py) -> int64_t {
    const uint8_t* p = f.pixels + size_t(py) * f.stride_bytes + size_t(px) * BytesPerPixel(f.format);
    if (f.format == PixelFormat::kGray8) return p[0];
    const bool rgb = f.format == PixelFormat::kRgb888;
    const int r = rgb ? p[0] : p[2], g = p[1], b = rgb ? p[2] : p[0];
    if (t.order == ChannelOrder::kGray) return (77 * r + 150 * g + 29 * b + 128) >> 8;
    const int values[3] = {r, g, b};
    return t.order == ChannelOrder::kRgb ? values[c] : values[2 - c];
  };
  const int64_t p =
      (2048 - ay.weight) *
          ((2048 - ax.weight) * channel(ax.first, ay.first) + ax.weight * channel(ax.second, ay.first)) +
      ay.weight * ((2048 - ax.weight) * channel(ax.first, ay.second) + ax.weight * channel(ax.second, ay.second));
  const int64_t acc = p * t.pixel_multiplier_q16[c] + int64_t{t.pixel_offset_q16[c]} * (int64_t{1} << 22);
  // Round half away from zero of acc / 2^38.
  const int64_t magnitude = ((acc < 0 ? -acc : acc) + (int64_t{1} << 37)) >> 38;
  return static_cast<int8_t>(std::clamp<int64_t>(acc < 0 ? -magnitude : magnitude, -128, 127));
}

TEST(Preprocess, EqualsTheDocumentedIntegerFormulaOnAnyThreadCount) {
  std::mt19937 rng(11);
  tools::ThreadPool two(2), three(3);
  const PixelFormat formats[] = {PixelFormat::kRgb888, PixelFormat::kBgr888, PixelFormat::kGray8};
  const ChannelOrder orders[] = {ChannelOrder::kRgb, ChannelOrder::kBgr, ChannelOrder::kGray};
  int64_t compared = 0;
  for (int trial = 0; trial < 18; ++trial) {
    const PixelFormat format = formats[trial % 3];
    const ChannelOrder order = orders[(trial / 3) % 3];
    const bool crop = trial >= 9;
    // Sizes past the 256-column tap table and frames both larger and smaller than the input.
    const int fw = std::uniform_int_distribution<int>(100, 700)(rng);
    const int fh = std::uniform_int_distribution<int>(60, 500)(rng);
    const int out_w = std::uniform_int_distribution<int>(200, 300)(rng);
    const int out_h = std::uniform_int_distribution<int>(150, 260)(rng);
    TestFrame tf = MakeFrame(fw, fh, trial % 4, format, rng);
    InputTransform t = MakeTransform(out_w, out_h, order, crop ? ResizeMode::kCenterCrop : ResizeMode::kWholeView,
                                     std::max(out_w, out_h) + trial);
    int32_t rw = 0, rh = 0;
    ASSERT_TRUE(ResizedSize(tf.frame, t, &rw, &rh).ok());
    const int cx = crop ? (rw - out_w) / 2 : 0, cy = crop ? (rh - out_h) / 2 : 0;
    const int ch = OutputChannels(t);
    const size_t size = size_t(out_w) * out_h * ch;
    std::vector<int8_t> one(size), with_two(size), with_three(size);
    ASSERT_TRUE(Preprocess(tf.frame, t, CropOffset{}, one.data(), size).ok());
    ASSERT_TRUE(Preprocess(tf.frame, t, CropOffset{}, with_two.data(), size, &two).ok());
    ASSERT_TRUE(Preprocess(tf.frame, t, CropOffset{}, with_three.data(), size, &three).ok());
    ASSERT_EQ(one, with_two) << "trial " << trial;
    ASSERT_EQ(one, with_three) << "trial " << trial;
    for (int y = 0; y < out_h; ++y) {
      for (int x = 0; x < out_w; ++x) {
        for (int c = 0; c < ch; ++c) {
          ASSERT_EQ(int(one[(size_t(y) * out_w + x) * ch + c]),
                    int(DocumentedValue(tf.frame, t, cx, cy, rw, rh, x, y, c)))
              << "trial " << trial << " at (" << x << ", " << y << ", " << c << ")";
          ++compared;
        }
      }
    }
  }
  EXPECT_GT(compared, 1000000);
}

TEST(Preprocess, SameSizeIsExactCopy) {
  std::mt19937 rng(1);
  TestFrame tf = MakeFrame(13, 9, 3, PixelFormat::kRgb888, rng);
  InputTransform t = MakeTransform(13, 9, ChannelOrder::kRgb, ResizeMode::kWholeView, 0);
  for (int c = 0; c < 3; ++c) t.pixel_multiplier_q16[c] = 1 << 16, t.pixel_offset_q16[c] = -128 * 65536;
  std::vector<int8_t> out(13 * 9 * 3);
  ASSERT_TRUE(Preprocess(tf.frame, t, CropOffset{}, out.data(), out.size()).ok());
  for (int y = 0; y < 9; ++y)
    for (int x = 0; x < 13; ++x)
      for (int c = 0; c < 3; ++c)
        ASSERT_EQ(out[(y * 13 + x) * 3 + c], int(tf.bytes[size_t(y) * tf.frame.stride_bytes + x * 3 + c]) - 128);
}

TEST(Preprocess, HalvingAveragesPairs) {
  // 4x2 gray -> 2x1: every output sits exactly between two columns and two rows.
  const uint8_t pixels[] = {10, 20, 30, 50, 30, 40, 70, 90};
  Frame f{pixels, sizeof(pixels), 4, 2, 4, PixelFormat::kGray8};
  InputTransform t = MakeTransform(2, 1, ChannelOrder::kGray, ResizeMode::kWholeView, 0);
  t.pixel_multiplier_q16[0] = 1 << 16;
  t.pixel_offset_q16[0] = -128 * 65536;
  int8_t out[2];
  ASSERT_TRUE(Preprocess(f, t, CropOffset{}, out, 2).ok());
  EXPECT_EQ(out[0], (10 + 20 + 30 + 40) / 4 - 128);
  EXPECT_EQ(out[1], (30 + 50 + 70 + 90) / 4 - 128);
}

TEST(Preprocess, CentreCropSizes) {
  const std::vector<uint8_t> pixels(640 * 480 * 3, 100);
  Frame f{pixels.data(), pixels.size(), 640, 480, 640 * 3, PixelFormat::kRgb888};
  InputTransform t = MakeTransform(224, 224, ChannelOrder::kRgb, ResizeMode::kCenterCrop, 256);
  int32_t rw = 0, rh = 0;
  ASSERT_TRUE(ResizedSize(f, t, &rw, &rh).ok());
  EXPECT_EQ(rw, 341);  // 640 * 256 / 480 = 341.33
  EXPECT_EQ(rh, 256);
  std::vector<int8_t> out(224 * 224 * 3);
  ASSERT_TRUE(Preprocess(f, t, CropOffset{117, 32}, out.data(), out.size()).ok());
  EXPECT_FALSE(Preprocess(f, t, CropOffset{118, 0}, out.data(), out.size()).ok());
  EXPECT_FALSE(Preprocess(f, t, CropOffset{0, 33}, out.data(), out.size()).ok());
}

TEST(Preprocess, RejectsBadArguments) {
  std::vector<uint8_t> pixels(10 * 10 * 3, 0);
  InputTransform t = MakeTransform(4, 4, ChannelOrder::kRgb, ResizeMode::kWholeView, 0);
  std::vector<int8_t> out(4 * 4 * 3);
  Frame good{pixels.data(), pixels.size(), 10, 10, 30, PixelFormat::kRgb888};
  ASSERT_TRUE(Preprocess(good, t, CropOffset{}, out.data(), out.size()).ok());

  Frame f = good;
  f.pixels = nullptr;
  EXPECT_EQ(Preprocess(f, t, CropOffset{}, out.data(), out.size()).code(), StatusCode::kInvalidArgument);
  f = good;
  f.stride_bytes = 29;
  EXPECT_FALSE(Preprocess(f, t, CropOffset{}, out.data(), out.size()).ok());
  f = good;
  f.size_bytes -= 1;
  Status s = Preprocess(f, t, CropOffset{}, out.data(), out.size());
  EXPECT_FALSE(s.ok());
  EXPECT_NE(std::string(s.message()).find("needs 300 bytes"), std::string::npos) << s.message();
  f = good;
  f.width = 0;
  EXPECT_FALSE(Preprocess(f, t, CropOffset{}, out.data(), out.size()).ok());
  f = good;
  f.format = static_cast<PixelFormat>(9);
  EXPECT_FALSE(Preprocess(f, t, CropOffset{}, out.data(), out.size()).ok());
  EXPECT_FALSE(Preprocess(good, t, CropOffset{}, out.data(), out.size() - 1).ok());
  EXPECT_FALSE(Preprocess(good, t, CropOffset{}, nullptr, out.size()).ok());
  InputTransform bad = t;
  bad.mode = ResizeMode::kCenterCrop;
  bad.resize_shorter_side = 3;  // smaller than the crop
  EXPECT_FALSE(Preprocess(good, bad, CropOffset{}, out.data(), out.size()).ok());
}

}  // namespace
}  // namespace kestrel
