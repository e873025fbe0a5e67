// Preprocessing against an independent double-precision bilinear resize, the documented integer
// formulas (bilinear and area) on any thread count, plus exact cases.
#include "kestrel/preprocess.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <random>
#include <string>
#include <utility>
#include <vector>

#include "tests/runtime/input_transform_for_test.h"
#include "tools/host/thread_pool.h"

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

// ImageNet-like folding: q = p * a + b with a about 0.9 and b about -120.
InputTransform MakeTransform(int width, int height, ChannelOrder order, ResizeMode mode, int shorter) {
  return test_support::TransformWithFold(width, height, order, mode, shorter, ResampleFilter::kBilinear,
                                         {58000, 61000, 60500}, {-120 * 65536, -118 * 65536, -101 * 65536});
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
struct DocumentedTap {
  int first, second, weight;
};

DocumentedTap BilinearTap(int index, int crop, int source, int resized) {
  int64_t u = (2 * int64_t{index + crop} + 1) * source * 32768 / resized - 32768;
  u = std::max<int64_t>(u, 0);
  DocumentedTap a{int(u >> 16), int(u >> 16) + 1, int(((u & 0xFFFF) + 16) >> 5)};
  if (a.first >= source - 1) a = DocumentedTap{source - 1, source - 1, 0};
  return a;
}

// Step 3: channel c of the source pixel (px, py) as the network sees it.
int64_t DocumentedChannel(const Frame& f, const InputTransform& t, int px, int py, int c) {
  const uint8_t* p = f.pixels + size_t(py) * f.stride_bytes + size_t(px) * BytesPerPixel(f.format);
  if (f.format == PixelFormat::kGray8) return p[0];
  const bool rgb = f.format == PixelFormat::kRgb888;
  const int r = rgb ? p[0] : p[2], g = p[1], b = rgb ? p[2] : p[0];
  if (t.order == ChannelOrder::kGray) return (77 * r + 150 * g + 29 * b + 128) >> 8;
  const int values[3] = {r, g, b};
  return t.order == ChannelOrder::kRgb ? values[c] : values[2 - c];
}

// Step 4 from P (Q22).
int8_t DocumentedQuantize(int64_t p, const InputTransform& t, int c) {
  const int64_t acc = p * t.pixel_multiplier_q16[c] + int64_t{t.pixel_offset_q16[c]} * (int64_t{1} << 22);
  // Round half away from zero of acc / 2^38.
  const int64_t magnitude = ((acc < 0 ? -acc : acc) + (int64_t{1} << 37)) >> 38;
  return static_cast<int8_t>(std::clamp<int64_t>(acc < 0 ? -magnitude : magnitude, -128, 127));
}

int8_t DocumentedValue(const Frame& f, const InputTransform& t, int crop_x, int crop_y, int rw, int rh, int x, int y,
                       int c) {
  const DocumentedTap ax = BilinearTap(x, crop_x, f.width, rw), ay = BilinearTap(y, crop_y, f.height, rh);
  auto channel = [&](int px, int py) { return DocumentedChannel(f, t, px, py, c); };
  const int64_t p =
      (2048 - ay.weight) *
          ((2048 - ax.weight) * channel(ax.first, ay.first) + ax.weight * channel(ax.second, ay.first)) +
      ay.weight * ((2048 - ax.weight) * channel(ax.first, ay.second) + ax.weight * channel(ax.second, ay.second));
  return DocumentedQuantize(p, t, c);
}

TEST(Preprocess, EqualsTheDocumentedIntegerFormulaOnAnyThreadCount) {
  std::mt19937 rng(11);
  host::ThreadPool two(2), three(3);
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

// The area rule (steps 2' and 4' of preprocess.h) written out the straightforward way: every
// source index's weight on an axis is the overlap of its pixel [i Wr, (i + 1) Wr) with the
// footprint [k Ws, (k + 1) Ws) (or the bilinear taps on an axis reduced by 2 or less), and V sums
// p * wx * wy over all index pairs with a weight. The optimised path (chunked taps, row sums
// shared between output rows, row tasks) must give exactly these bytes.
struct ReferenceAxis {
  std::vector<std::pair<int, int64_t>> taps;  // (source index, weight), weights > 0 only
  int64_t total = 0;
};

ReferenceAxis ReferenceAxisOf(int index, int crop, int source, int resized, bool area) {
  ReferenceAxis axis;
  if (!area) {
    const DocumentedTap tap = BilinearTap(index, crop, source, resized);
    axis.taps = {{tap.first, 2048 - tap.weight}, {tap.second, tap.weight}};
    axis.total = 2048;
    return axis;
  }
  const int64_t k = index + crop;
  for (int i = 0; i < source; ++i) {
    const int64_t overlap = std::min<int64_t>(int64_t{i + 1} * resized, (k + 1) * source) -
                            std::max<int64_t>(int64_t{i} * resized, k * source);
    if (overlap > 0) axis.taps.push_back({i, overlap});
  }
  axis.total = source;
  return axis;
}

std::vector<ReferenceAxis> ReferenceAxes(int outputs, int crop, int source, int resized, ResampleFilter filter) {
  const bool area = filter == ResampleFilter::kAreaWhenReducing && source > 2 * resized;
  std::vector<ReferenceAxis> axes;
  for (int i = 0; i < outputs; ++i) axes.push_back(ReferenceAxisOf(i, crop, source, resized, area));
  return axes;
}

std::vector<int8_t> ReferenceAreaPreprocess(const Frame& f, const InputTransform& t, int crop_x, int crop_y, int rw,
                                            int rh) {
  const std::vector<ReferenceAxis> xs = ReferenceAxes(t.width, crop_x, f.width, rw, t.resample);
  const std::vector<ReferenceAxis> ys = ReferenceAxes(t.height, crop_y, f.height, rh, t.resample);
  const int ch = OutputChannels(t);
  std::vector<int8_t> out(size_t(t.width) * t.height * ch);
  for (int y = 0; y < t.height; ++y) {
    for (int x = 0; x < t.width; ++x) {
      const uint64_t d = uint64_t(xs[x].total * ys[y].total);
      const uint64_t n = ((uint64_t{1} << 55) + d) / (2 * d);
      for (int c = 0; c < ch; ++c) {
        uint64_t v = 0;
        for (const auto& [j, wy] : ys[y].taps) {
          for (const auto& [i, wx] : xs[x].taps) v += uint64_t(DocumentedChannel(f, t, i, j, c) * wx * wy);
        }
        const int64_t p = int64_t((v * n + (uint64_t{1} << 31)) >> 32);
        out[(size_t(y) * t.width + x) * ch + c] = DocumentedQuantize(p, t, c);
      }
    }
  }
  return out;
}

struct AreaCase {
  int frame_width, frame_height, out_width, out_height;
  PixelFormat format;
  ChannelOrder order;
  bool crop;
  int shorter;  // crop only
};

// Runs `c` on 1 to 4 threads and against the reference; returns how many values it compared.
int64_t CheckAreaCase(const AreaCase& c, std::mt19937& rng, int trial) {
  static host::ThreadPool two(2), three(3), four(4);
  TestFrame tf = MakeFrame(c.frame_width, c.frame_height, trial % 5, c.format, rng);
  InputTransform t = MakeTransform(c.out_width, c.out_height, c.order,
                                   c.crop ? ResizeMode::kCenterCrop : ResizeMode::kWholeView, c.shorter);
  t.resample = ResampleFilter::kAreaWhenReducing;
  int32_t rw = 0, rh = 0;
  EXPECT_TRUE(ResizedSize(tf.frame, t, &rw, &rh).ok());
  CropOffset crop;  // centred, or a random offset inside the resized frame
  if (c.crop && trial % 2 == 1) {
    crop.x = std::uniform_int_distribution<int>(0, rw - c.out_width)(rng);
    crop.y = std::uniform_int_distribution<int>(0, rh - c.out_height)(rng);
  }
  const int cx = !c.crop ? 0 : (crop.x == CropOffset::kCentred ? (rw - c.out_width) / 2 : crop.x);
  const int cy = !c.crop ? 0 : (crop.y == CropOffset::kCentred ? (rh - c.out_height) / 2 : crop.y);
  const std::vector<int8_t> expected = ReferenceAreaPreprocess(tf.frame, t, cx, cy, rw, rh);
  WorkerPool* pools[] = {nullptr, &two, &three, &four};
  for (WorkerPool* pool : pools) {
    std::vector<int8_t> out(expected.size());
    const Status s = Preprocess(tf.frame, t, crop, out.data(), out.size(), pool);
    EXPECT_TRUE(s.ok()) << s.message();
    if (out != expected) {
      size_t i = 0;
      while (out[i] == expected[i]) ++i;
      ADD_FAILURE() << "trial " << trial << ": " << c.frame_width << "x" << c.frame_height << " -> " << c.out_width
                    << "x" << c.out_height << (c.crop ? " crop" : "") << " on "
                    << (pool == nullptr ? 1 : pool->thread_count()) << " threads: value " << i << " is " << int(out[i])
                    << ", the reference " << int(expected[i]);
      return 0;
    }
  }
  return int64_t(expected.size());
}

TEST(PreprocessArea, EqualsTheReferenceFormulaOnAnyThreadCount) {
  std::mt19937 rng(23);
  const PixelFormat formats[] = {PixelFormat::kRgb888, PixelFormat::kBgr888, PixelFormat::kGray8};
  const ChannelOrder orders[] = {ChannelOrder::kRgb, ChannelOrder::kBgr, ChannelOrder::kGray};
  std::vector<AreaCase> cases = {
      {1920, 1080, 224, 224, PixelFormat::kRgb888, ChannelOrder::kRgb, false, 0},  // Cambridge, whole view
      {640, 480, 96, 96, PixelFormat::kRgb888, ChannelOrder::kRgb, false, 0},      // 7-Scenes, whole view
      {640, 480, 96, 96, PixelFormat::kBgr888, ChannelOrder::kGray, true, 110},    // crop, gray network
      {1920, 1080, 224, 224, PixelFormat::kGray8, ChannelOrder::kBgr, true, 256},  // crop, gray frame
      // Footprints wider than the 128-pixel column buffer (factors 600, 1250, 725).
      {3001, 41, 5, 3, PixelFormat::kRgb888, ChannelOrder::kRgb, false, 0},
      {2500, 700, 2, 3, PixelFormat::kGray8, ChannelOrder::kGray, false, 0},
      {2900, 300, 4, 4, PixelFormat::kBgr888, ChannelOrder::kGray, false, 0},
  };
  // Random sizes, strides and reduction factors from 1 to 20 on each axis, integer ones included.
  for (int trial = 0; trial < 72; ++trial) {
    std::uniform_real_distribution<double> factor(1.0, 20.0);
    const double fx = trial % 6 == 0 ? double(1 + trial % 20) : factor(rng);
    const double fy = trial % 6 == 0 ? fx : (trial % 6 == 1 ? std::min(fx, 2.0) : factor(rng));
    const int out_w = std::uniform_int_distribution<int>(1, 70)(rng);
    const int out_h = std::uniform_int_distribution<int>(1, 50)(rng);
    const bool crop = trial % 3 == 2;
    AreaCase c{int(std::lround(out_w * fx)), int(std::lround(out_h * fy)), out_w, out_h,
               formats[trial % 3],           orders[(trial / 3) % 3],      crop,  0};
    if (crop) {
      // Shorter side between the crop's longer side and 1.5 times it: the crop leaves up to a third.
      const int longer = std::max(out_w, out_h);
      c.shorter = std::uniform_int_distribution<int>(longer, longer + longer / 2)(rng);
    }
    cases.push_back(c);
  }
  int64_t compared = 0;
  for (size_t i = 0; i < cases.size(); ++i) compared += CheckAreaCase(cases[i], rng, int(i));
  EXPECT_GT(compared, 500000);
}

TEST(PreprocessArea, WithoutReductionBeyondTwoEqualsBilinear) {
  std::mt19937 rng(5);
  for (int trial = 0; trial < 30; ++trial) {
    const int out_w = std::uniform_int_distribution<int>(1, 120)(rng);
    const int out_h = std::uniform_int_distribution<int>(1, 120)(rng);
    // Up to exactly 2 (not beyond) on each axis, and enlargements.
    const int fw = std::uniform_int_distribution<int>(std::max(1, out_w / 3), 2 * out_w)(rng);
    const int fh = std::uniform_int_distribution<int>(std::max(1, out_h / 3), 2 * out_h)(rng);
    TestFrame tf = MakeFrame(fw, fh, trial % 3, PixelFormat::kRgb888, rng);
    InputTransform t = MakeTransform(out_w, out_h, ChannelOrder::kRgb, ResizeMode::kWholeView, 0);
    std::vector<int8_t> bilinear(size_t(out_w) * out_h * 3), area(bilinear.size());
    ASSERT_TRUE(Preprocess(tf.frame, t, CropOffset{}, bilinear.data(), bilinear.size()).ok());
    t.resample = ResampleFilter::kAreaWhenReducing;
    ASSERT_TRUE(Preprocess(tf.frame, t, CropOffset{}, area.data(), area.size()).ok());
    ASSERT_EQ(area, bilinear) << "trial " << trial << ": " << fw << "x" << fh << " -> " << out_w << "x" << out_h;
  }
}

TEST(PreprocessArea, AveragesExactFootprints) {
  // A 5x1 gray row into 2x1 (factor 2.5): output 0 covers columns 0, 1 and half of 2, output 1
  // the other half of 2, then 3 and 4; q = p - 128.
  const uint8_t row[] = {10, 20, 30, 40, 50};
  Frame f{row, sizeof(row), 5, 1, 5, PixelFormat::kGray8};
  InputTransform t = MakeTransform(2, 1, ChannelOrder::kGray, ResizeMode::kWholeView, 0);
  t.resample = ResampleFilter::kAreaWhenReducing;
  t.pixel_multiplier_q16[0] = 1 << 16;
  t.pixel_offset_q16[0] = -128 * 65536;
  int8_t out[2];
  ASSERT_TRUE(Preprocess(f, t, CropOffset{}, out, 2).ok());
  EXPECT_EQ(out[0], (2 * 10 + 2 * 20 + 30) / 5 - 128);  // 18
  EXPECT_EQ(out[1], (30 + 2 * 40 + 2 * 50) / 5 - 128);  // 42
  // 9x3 into 3x1: the mean of each 3x3 block.
  std::vector<uint8_t> block(27);
  for (int i = 0; i < 27; ++i) block[size_t(i)] = uint8_t(i * 9);
  Frame g{block.data(), block.size(), 9, 3, 9, PixelFormat::kGray8};
  t.width = 3;
  int8_t means[3];
  ASSERT_TRUE(Preprocess(g, t, CropOffset{}, means, 3).ok());
  for (int b = 0; b < 3; ++b) {
    int sum = 0;
    for (int y = 0; y < 3; ++y)
      for (int x = 0; x < 3; ++x) sum += block[size_t(y * 9 + b * 3 + x)];
    EXPECT_EQ(means[b], sum / 9 - 128) << "block " << b;  // sums are multiples of 9
  }
}

TEST(PreprocessArea, UniformFramesKeepTheirValue) {
  // The normalisation N is round(2^54 / D), not exact: a uniform frame still gives the bilinear
  // (exact) bytes for every 8-bit value, channel fold and reduction factor tried here.
  std::vector<uint8_t> pixels(size_t(700) * 500 * 3);
  Frame f{pixels.data(), pixels.size(), 700, 500, 700 * 3, PixelFormat::kRgb888};
  const int sizes[][2] = {{224, 224}, {96, 96}, {311, 100}, {37, 29}};
  for (int value = 0; value < 256; ++value) {
    std::fill(pixels.begin(), pixels.end(), uint8_t(value));
    for (const auto& size : sizes) {
      InputTransform t = MakeTransform(size[0], size[1], ChannelOrder::kRgb, ResizeMode::kWholeView, 0);
      std::vector<int8_t> bilinear(size_t(size[0]) * size[1] * 3), area(bilinear.size());
      ASSERT_TRUE(Preprocess(f, t, CropOffset{}, bilinear.data(), bilinear.size()).ok());
      t.resample = ResampleFilter::kAreaWhenReducing;
      ASSERT_TRUE(Preprocess(f, t, CropOffset{}, area.data(), area.size()).ok());
      ASSERT_EQ(area, bilinear) << "value " << value << " into " << size[0] << "x" << size[1];
    }
  }
}

// Largest minus smallest output value.
int Spread(const std::vector<int8_t>& values) {
  const auto [low, high] = std::minmax_element(values.begin(), values.end());
  return int(*high) - int(*low);
}

TEST(PreprocessArea, FinePatternsDoNotAlias) {
  // 640x480 gray frames of a one-pixel checkerboard and of one-pixel vertical stripes, into 96x96
  // (factors 6.67 and 5) with q = p - 128: the true average is 127.5 everywhere for the
  // checkerboard; for stripes a footprint of 6.67 columns holds 3 or 4 bright ones, so its mean
  // lies within 255 / 6.67 / 2 (about 19) of 127.5. Bilinear taps land on single pixels instead.
  std::vector<uint8_t> checker(640 * 480), stripes(640 * 480);
  for (int y = 0; y < 480; ++y) {
    for (int x = 0; x < 640; ++x) {
      checker[size_t(y) * 640 + x] = (x + y) % 2 == 0 ? 255 : 0;
      stripes[size_t(y) * 640 + x] = x % 2 == 0 ? 255 : 0;
    }
  }
  InputTransform t = MakeTransform(96, 96, ChannelOrder::kGray, ResizeMode::kWholeView, 0);
  t.pixel_multiplier_q16[0] = 1 << 16;
  t.pixel_offset_q16[0] = -128 * 65536;
  auto spread = [&](const std::vector<uint8_t>& pixels, ResampleFilter filter) {
    Frame f{pixels.data(), pixels.size(), 640, 480, 640, PixelFormat::kGray8};
    t.resample = filter;
    std::vector<int8_t> out(96 * 96);
    EXPECT_TRUE(Preprocess(f, t, CropOffset{}, out.data(), out.size()).ok());
    return Spread(out);
  };
  const int checker_area = spread(checker, ResampleFilter::kAreaWhenReducing);
  const int checker_bilinear = spread(checker, ResampleFilter::kBilinear);
  const int stripes_area = spread(stripes, ResampleFilter::kAreaWhenReducing);
  const int stripes_bilinear = spread(stripes, ResampleFilter::kBilinear);
  std::printf("max - min over the 96x96 output: checkerboard area %d, bilinear %d; stripes area %d, bilinear %d\n",
              checker_area, checker_bilinear, stripes_area, stripes_bilinear);
  EXPECT_LE(checker_area, 8);
  EXPECT_LE(stripes_area, 40);
  EXPECT_GT(checker_bilinear, 100);
  EXPECT_GT(stripes_bilinear, 100);
}

TEST(PreprocessArea, RejectsAnUnknownFilter) {
  std::vector<uint8_t> pixels(10 * 10 * 3, 0);
  Frame f{pixels.data(), pixels.size(), 10, 10, 30, PixelFormat::kRgb888};
  InputTransform t = MakeTransform(4, 4, ChannelOrder::kRgb, ResizeMode::kWholeView, 0);
  t.resample = static_cast<ResampleFilter>(2);
  std::vector<int8_t> out(4 * 4 * 3);
  const Status s = Preprocess(f, t, CropOffset{}, out.data(), out.size());
  EXPECT_EQ(s.code(), StatusCode::kInvalidArgument);
  EXPECT_NE(std::string(s.message()).find("resample"), std::string::npos) << s.message();
}

}  // namespace
}  // namespace kestrel
